// A live session's page: input goes to the server's websocket, the HUD comes back.
"use strict";

(() => {
  const root = document.querySelector(".live");
  const inputUrl = new URL(root.dataset.inputUrl, window.location.href);
  inputUrl.protocol = inputUrl.protocol === "https:" ? "wss:" : "ws:";
  const hud = (id) => document.getElementById(id);
  const SESSION_GONE = [4404, 4410]; // the server's close codes: unknown session, session ended
  let socket = null;

  function connect() {
    socket = new WebSocket(inputUrl);
    hud("hud-connection").textContent = "connecting";
    socket.onopen = () => (hud("hud-connection").textContent = "connected");
    socket.onclose = (event) => {
      if (SESSION_GONE.includes(event.code)) {
        hud("hud-connection").textContent = `ended: ${event.reason || "this session is over"}`;
        return; // nothing to reconnect to
      }
      hud("hud-connection").textContent = "reconnecting";
      setTimeout(connect, 1000);
    };
    socket.onmessage = (event) => {
      const message = JSON.parse(event.data);
      if (message.type === "hud") {
        hud("hud-mode").textContent = message.mode;
        hud("hud-switches").textContent = message.mode_switches;
        hud("hud-time").textContent = `${message.t.toFixed(1)} s`;
        hud("hud-success").textContent = message.success ? "done" : "not done";
      } else if (message.type === "error") {
        console.error("the server refused a message:", message.detail);
      }
    };
  }

  const input = new PointAndGoInput.Input((sample, source) => {
    hud("hud-input").textContent = source === "gamepad" ? input.gamepadName : "keyboard";
    if (socket && socket.readyState === WebSocket.OPEN) {
      socket.send(JSON.stringify({ type: "input", axes: sample.axes, buttons: sample.buttons }));
    }
  });
  window.pointandgoInput = input; // for tests and the curious

  // The 3D view is same-origin: its key presses count too.
  const view = document.getElementById("view");
  view.addEventListener("load", () => input.listenTo(view.contentWindow));

  hud("reset").addEventListener("click", () => {
    if (socket && socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify({ type: "reset" }));
  });
  connect();
})();
