// A live session's page: input goes to the server's websocket, the HUD comes back.
//
// The page also watches its own input rate. A slow 3D view starves the page's script
// (in a browser that composites in software, each frame of the view is read back on
// the page's thread, which waits for the drawing), and a page that sends input a few
// times a second cannot drive the arm; below SLOW_SEND_HZ for more than SLOW_FOR_MS
// the page says so and lowers what the view costs, a step at a time. It reports its
// rate to the server about once a second ({"type": "client"}), so that a trial can be
// flagged later.
"use strict";

(() => {
  const root = document.querySelector(".live");
  const inputUrl = new URL(root.dataset.inputUrl, window.location.href);
  inputUrl.protocol = inputUrl.protocol === "https:" ? "wss:" : "ws:";
  const hud = (id) => document.getElementById(id);
  const view = document.getElementById("view");

  // The server's close codes that mean there is nothing to reconnect to: a study
  // trial's result stored, unknown session, driven from another page now, session
  // ended. The page learns of it from a "pointandgo:ended" event. Their reason is a
  // sentence for the participant; these are for a server that sends none.
  const SESSION_GONE = {
    4000: "This trial is over.",
    4404: "There is no such session (it may have ended).",
    4409: "This session is now driven from another page.",
    4410: "This session has ended.",
  };
  const CONNECTION_LOST =
    "The connection to the robot dropped, and the robot has stopped. Trying again: you do not need to do anything.";
  const REPORT_MS = 1000; // the client report, about once a second (the contract)
  const SLOW_SEND_HZ = 30; // below this the arm cannot follow the stick smoothly
  const SLOW_FOR_MS = 1000;
  // A pause longer than this between two sends counts as that pause's rate (1000 / pause
  // Hz): a page that sends 35 times a second in bursts, with a 470 ms pause each second
  // (measured here with software compositing), lets the arm stop each second (the
  // server holds the arm after 0.15 s without input).
  const PAUSE_MS = 100;
  // While the view starts (script, scene, shaders: seconds after its load event) the
  // page is busy anyway: after each (re)load of the view the rate counts once it has
  // been fast once, or VIEW_LOAD_MS on. A frame cap is given CAP_SETTLE_MS to tell.
  const VIEW_LOAD_MS = 10000;
  const CAP_SETTLE_MS = 3000;
  // What lowering the view does, step by step. frames: a cap on the view's animation
  // frames, so that the page's own script gets time between them (viser has no
  // frame-rate option of its own), applied at once; pixelRatio: viser's fixedDpr URL
  // option (the view draws a fraction of the pixels, scaled up), which it reads only
  // when it starts: the view reloads, and stalls the page for a few seconds, so that
  // is done once, last. view_reduced also tells the server.
  const VIEW_STEPS = [
    { pixelRatio: 1, frames: null },
    { pixelRatio: 1, frames: { maxFps: 20, idleRatio: 1 } },
    { pixelRatio: 0.25, frames: { maxFps: 10, idleRatio: 2 } },
  ];
  // Measured closure (0 open .. 1 closed): fingers closed on nothing reach about 1.0;
  // stopped short of GRIPPER_SHUT, they are closed on something.
  const GRIPPER_SHUT = 0.9;
  const GRIPPER_MOVING = 0.01; // closure change between two HUD messages (0.1 s) that is motion
  const LAST_MINUTE_S = 60; // a trial with a time limit announces its last minute

  let socket = null;
  let ended = false;
  let viewStep = 0;
  let lastHud = null;

  function announce(text) {
    hud("hud-announce").textContent = text;
  }

  function setNotice(text) {
    const notice = hud("hud-notice");
    notice.textContent = text;
    notice.hidden = !text;
  }

  function connect() {
    socket = new WebSocket(inputUrl);
    hud("hud-connection").textContent = "connecting";
    socket.onopen = () => {
      hud("hud-connection").textContent = "connected";
      if (hud("hud-notice").textContent === CONNECTION_LOST) setNotice("");
    };
    socket.onclose = (event) => {
      if (event.code in SESSION_GONE) {
        ended = true;
        const reason = event.reason || SESSION_GONE[event.code];
        hud("hud-connection").textContent = "ended";
        if (hud("reset")) hud("reset").disabled = true;
        // A page that says it itself (a study trial's) cancels the event: said once.
        const ending = new CustomEvent("pointandgo:ended", { cancelable: true, detail: { code: event.code, reason } });
        if (window.dispatchEvent(ending)) {
          setNotice(reason);
          announce(reason);
        }
        return; // nothing to reconnect to
      }
      hud("hud-connection").textContent = "reconnecting";
      hud("hud-robot").textContent = "stopped: reconnecting";
      setNotice(CONNECTION_LOST);
      setTimeout(connect, 1000);
    };
    socket.onmessage = (event) => {
      const message = JSON.parse(event.data);
      if (message.type === "hud") showHud(message);
      else if (message.type === "error") console.error("the server refused a message:", message.detail);
    };
  }

  function send(message) {
    if (!socket || socket.readyState !== WebSocket.OPEN) return false;
    socket.send(JSON.stringify(message));
    return true;
  }

  // ---- the HUD ----

  function showHud(message) {
    const before = lastHud;
    const limit = message.time_limit_s;
    hud("hud-mode").textContent = message.mode ?? "-"; // a study trial of SCL says none
    hud("hud-switches").textContent = message.mode_switches;
    hud("hud-time").textContent = timeWords(message.t, message.time_limit_s);
    hud("hud-success").textContent = message.success ? "done" : "not done";
    hud("hud-gripper").textContent = gripperWords(message, before);
    hud("hud-progress").textContent = progressWords(message.progress || {});
    hud("hud-robot").textContent = message.trial_over
      ? "holding still: the run has ended"
      : message.input_stale
        ? "stopped: no input is reaching it"
        : "following the input";
    const rtf = message.real_time_factor;
    hud("hud-speed").textContent =
      typeof rtf === "number"
        ? `${Math.round(rtf * 100)} % of real time${rtf < 0.9 ? " (the server is busy: the arm is slower)" : ""}`
        : "-";
    if (message.instruction) hud("instruction").textContent = message.instruction;
    if (before) {
      if (message.trial !== before.trial) {
        announce(`New trial. ${message.instruction}`);
      } else if (message.mode !== before.mode) {
        announce(`Mode: ${message.mode}.`);
      } else if (message.success && !before.success) {
        announce("Task done.");
      } else if (limit && before.t < limit - LAST_MINUTE_S && message.t >= limit - LAST_MINUTE_S) {
        announce("One minute left.");
      }
    }
    lastHud = message;
    window.pointandgoLive.hud = message;
  }

  const clock = (seconds) => `${Math.floor(seconds / 60)}:${String(Math.floor(seconds % 60)).padStart(2, "0")}`;

  // A study trial's time against its limit ("0:41 of 5:00"); else the time so far.
  function timeWords(t, limit) {
    return typeof limit === "number" ? `${clock(Math.min(t, limit))} of ${clock(limit)}` : `${t.toFixed(1)} s`;
  }

  function gripperWords(message, before) {
    const closure = message.gripper;
    if (typeof closure !== "number") return "-";
    const closing = message.gripper_command;
    const moving = before && typeof before.gripper === "number" && Math.abs(closure - before.gripper) > GRIPPER_MOVING;
    if (closing >= 0.5) {
      if (moving) return "closing";
      return closure < GRIPPER_SHUT ? "closed, holding something" : "closed";
    }
    if (moving) return "opening";
    return closure > 0.1 ? "open, not fully" : "open";
  }

  const cm = (metres) => `${Math.round(metres * 100)} cm`;
  const times = (n) => (n === 1 ? "once" : `${n} times`);

  // Each task's progress figures (scenes/tasks/*.py) in words; unknown ones as they are.
  function progressWords(p) {
    const words = [];
    if ("door_angle_deg" in p) words.push(`door open ${Math.round(p.door_angle_deg)}°`);
    if ("particles_in_bowl" in p) {
      const total = p.particles_in_bowl + (p.particles_in_box ?? 0) + (p.particles_spilled ?? 0);
      words.push(`cereal in the bowl: ${p.particles_in_bowl} of ${total}`);
      if (p.particles_spilled) words.push(`${p.particles_spilled} spilled`);
    }
    if ("dot_on_board" in p) {
      if (!p.dot_on_board) words.push("laser dot: off the board");
      else {
        words.push(`laser dot: ${cm(p.dot_to_target_m)} from the target`);
        if (p.dwell_s > 0) words.push(`held on it ${p.dwell_s.toFixed(1)} s`);
      }
    }
    if ("banana_to_bowl_m" in p) {
      words.push(p.banana_in_bowl ? "banana in the bowl" : `banana ${cm(p.banana_to_bowl_m)} from the bowl`);
    }
    if ("pinch_to_opening_m" in p) {
      words.push(`opening ${cm(p.pinch_to_opening_m)} away`);
      if (p.goalpost_touches) words.push(`goalpost touched ${times(p.goalpost_touches)}`);
    }
    return words.join("; ") || "-";
  }

  // ---- the input rate, and a cheaper view when it is too low ----

  let sends = 0;
  let lastSend = null;
  let longestPause = 0; // between two sends, since the last report [ms]
  let lastReport = performance.now();
  let slowMs = 0;
  let loadingSince = performance.now(); // the view's (re)load began; null once the rate counts
  let quietUntil = 0;

  const perSecond = (hz) => {
    const n = Math.round(hz);
    if (n === 0) return "less than once a second";
    return n === 1 ? "once a second" : `${n} times a second`;
  };

  function report() {
    const now = performance.now();
    const elapsed = now - lastReport;
    lastReport = now;
    const pause = Math.max(longestPause, lastSend === null ? 0 : now - lastSend);
    // The rate the page kept up: its sends over the last second, or what its longest
    // pause amounts to, if that was long enough to stop the arm.
    const sendHz = Math.min((sends * 1000) / elapsed, pause > PAUSE_MS ? 1000 / pause : Infinity);
    sends = 0;
    longestPause = 0;
    if (!socket || socket.readyState !== WebSocket.OPEN || ended || document.hidden) {
      slowMs = 0; // a hidden page is throttled by the browser, not slow
      lastSend = null;
      return;
    }
    window.pointandgoLive.sendHz = sendHz;
    if (loadingSince !== null && (sendHz >= SLOW_SEND_HZ || now - loadingSince > VIEW_LOAD_MS)) {
      loadingSince = null;
    }
    const measured = loadingSince === null && now > quietUntil;
    slowMs = sendHz < SLOW_SEND_HZ && measured ? slowMs + elapsed : 0;
    if (slowMs > SLOW_FOR_MS && viewStep < VIEW_STEPS.length - 1) {
      lowerView(sendHz, now);
    } else if (slowMs > SLOW_FOR_MS) {
      setNotice(
        `This browser is still too slow: it sends the stick ${perSecond(sendHz)} ` +
          `(${SLOW_SEND_HZ} are needed), so the arm may stop and start. ` +
          "A computer with graphics acceleration, or fewer other programs, helps.",
      );
    } else if (viewStep > 0 && measured && sendHz >= SLOW_SEND_HZ) {
      setNotice(`The 3D view is drawn with less detail, so that the stick keeps up (${perSecond(sendHz)}).`);
    }
    send({ type: "client", send_hz: Math.round(sendHz * 10) / 10, view_reduced: viewStep > 0 });
  }

  function lowerView(sendHz, now) {
    viewStep += 1;
    slowMs = 0;
    window.pointandgoLive.viewStep = viewStep;
    const text =
      `This browser draws the 3D view too slowly: it sent the stick only ${perSecond(sendHz)} ` +
      `(${SLOW_SEND_HZ} are needed). The view is now drawn with less detail.`;
    setNotice(text);
    announce(text);
    const { pixelRatio, frames } = VIEW_STEPS[viewStep];
    if (pixelRatio === VIEW_STEPS[viewStep - 1].pixelRatio) {
      PointAndGoViewFrames.capFrames(view.contentWindow, frames);
      quietUntil = now + CAP_SETTLE_MS;
      return;
    }
    loadingSince = now;
    const url = new URL(view.src);
    url.searchParams.set("fixedDpr", String(pixelRatio * (window.devicePixelRatio || 1)));
    view.src = url.toString(); // its load event caps its frames
  }

  // ---- input ----

  const GAMEPAD_GONE =
    "Your joystick or gamepad is no longer seen: plug it in again, or press one of its buttons. " +
    "The keyboard still works.";

  // A gamepad that goes away mid-run is said: for many participants it is the only way to drive.
  function sourceChanged(before, now) {
    if (before === "gamepad" && now === "keyboard") {
      setNotice(GAMEPAD_GONE);
      announce(GAMEPAD_GONE);
    } else if (before === "keyboard" && now === "gamepad" && hud("hud-notice").textContent === GAMEPAD_GONE) {
      setNotice("");
      announce("Your joystick or gamepad is back.");
    }
  }

  const KEY_WORDS = {
    "y+": "tilt forward (y)", "y-": "tilt back (y)", "x-": "tilt left (x)", "x+": "tilt right (x)",
    "twist+": "twist left", "twist-": "twist right",
    mode: "switch mode", close: "close the gripper", open: "open the gripper",
  };

  // A system in one mode (SCL; an ablation) has no mode to switch, so no mode key and no
  // mode rows in the HUD: the mode never changes and the switches stay 0 (and SCL's mode,
  // its name, is not for a participant who knows it only as "System B").
  const oneMode = root.dataset.modeCount === "1";
  const noTwist = root.dataset.twist === "unused";
  if (oneMode) {
    for (const id of ["hud-mode", "hud-switches"]) {
      const value = hud(id);
      value.hidden = true;
      value.previousElementSibling.hidden = true; // its <dt>
    }
  }

  // The keys of the mapping in use, one row per control that has any.
  function showKeys(inUse) {
    const table = document.getElementById("keys");
    const inputs = inUse.inputs || PointAndGoInput.DEFAULT_INPUTS;
    for (const [control, words] of Object.entries(KEY_WORDS)) {
      if (control === "mode" && oneMode) continue; // the mode button does nothing then
      if (control.startsWith("twist") && noTwist) continue; // nor the twist, in SCL
      const keys = inputs[control].filter((binding) => binding.key !== undefined);
      if (keys.length === 0) continue;
      const row = table.insertRow();
      const cell = row.insertCell();
      for (const binding of keys) {
        const kbd = document.createElement("kbd");
        kbd.textContent = PointAndGoInput.describeBinding(binding).replace(/^key /, "");
        cell.append(kbd, " ");
      }
      row.insertCell().textContent = words;
    }
  }

  // A study participant's mapping comes with the page; otherwise the one saved here.
  const mapping = root.dataset.mapping ? JSON.parse(root.dataset.mapping) : null;
  let lastSource = null;
  const input = new PointAndGoInput.Input((sample, source) => {
    hud("hud-input").textContent = source === "gamepad" ? input.gamepadName : "keyboard";
    if (source !== lastSource) sourceChanged(lastSource, source);
    lastSource = source;
    if (!ended && send({ type: "input", axes: sample.axes, buttons: sample.buttons })) {
      const now = performance.now();
      if (lastSend !== null) longestPause = Math.max(longestPause, now - lastSend);
      lastSend = now;
      sends += 1;
    }
  }, { mapping, claimKeys: true });
  window.pointandgoInput = input; // for tests and the curious
  window.pointandgoLive = { sendHz: null, viewStep: 0, hud: null };

  // Once per page the view loads (each reload of it too): its keys, its notices (a study
  // participant is told what matters in the HUD, in words for them, not by viser), its
  // frame cap (web/static/view-frames.js).
  PointAndGoViewFrames.eachView(view, (frame) => {
    input.listenTo(frame); // the 3D view's key presses count too
    if (root.dataset.study !== undefined) PointAndGoViewFrames.hideNotices(frame);
    const { frames } = VIEW_STEPS[viewStep];
    if (frames) PointAndGoViewFrames.capFrames(frame, frames);
  });

  if (hud("reset")) hud("reset").addEventListener("click", () => send({ type: "reset" }));
  showKeys(input.mappingFor(PointAndGoInput.firstGamepad()));
  setInterval(report, REPORT_MS);
  connect();
})();
