// A recorded trial's replay (web/templates/admin/replay.html): starts the playback, shows
// its 3D view (its notices hidden, its frames capped: web/static/view-frames.js), sends
// the controls (play, pause, seek, speed) to its JSON API with the page's CSRF token,
// and shows the logged input and mode at the playhead.
"use strict";

(function () {
  const POLL_MS = 100;
  const root = document.getElementById("replay");
  if (!root) return;
  const headers = { "Content-Type": "application/json", "X-CSRF-Token": root.dataset.csrf };
  const $ = (id) => document.getElementById(id);
  const play = $("play");
  const seek = $("seek");
  const speed = $("speed");
  const status = $("replay-status");
  PointAndGoViewFrames.watchOnly($("view"));
  let playback = null; // the server's answer to the start: token, urls
  let state = null;
  let dragging = false;
  let stopped = false;
  // Controls sent so far: a state that left the server before the latest control was
  // sent is older than that control's answer, and is not shown (polls and controls
  // overlap; shown late, an old poll made Pause send play).
  let controls = 0;

  async function answer(response) {
    const body = await response.json().catch(() => ({}));
    if (!response.ok) {
      // The server's refusal is a whole sentence for people; say it as it is.
      const error = new Error(body.detail || "the server answered " + response.status);
      error.said = Boolean(body.detail);
      throw error;
    }
    return body;
  }

  async function start() {
    try {
      playback = await answer(await fetch(root.dataset.playbackUrl, { method: "POST", headers }));
    } catch (error) {
      status.textContent = error.said ? error.message : "The replay could not start: " + error.message;
      return;
    }
    // The view connects to its own socket (the server's choice, never the page's).
    if (playback.viewer_url) $("view").src = playback.viewer_url;
    seek.max = playback.state.duration_s;
    for (const control of [play, seek, speed]) control.disabled = false;
    show(playback.state);
    poll();
  }

  async function control(body) {
    if (!playback) return;
    const mine = ++controls;
    try {
      const after = await answer(
        await fetch(playback.control_url, { method: "POST", headers, body: JSON.stringify(body) }),
      );
      if (mine === controls) show(after);
    } catch (error) {
      status.textContent = "Not done: " + error.message;
    }
  }

  async function poll() {
    if (stopped) return;
    const before = controls;
    try {
      const now = await answer(await fetch(playback.state_url, { credentials: "same-origin" }));
      if (before === controls) show(now);
    } catch (error) {
      status.textContent = error.message + " Reload the page to start the replay again.";
      for (const control of [play, seek, speed]) control.disabled = true;
      return;
    }
    window.setTimeout(poll, POLL_MS);
  }

  function axis(name, value) {
    $("axis-" + name).textContent = value.toFixed(2);
    const fill = $("bar-" + name);
    fill.style.left = 50 + Math.min(0, value) * 50 + "%";
    fill.style.width = Math.abs(value) * 50 + "%";
  }

  function distance(metres) {
    return metres < 1e-3 ? (1e6 * metres).toFixed(2) + " µm" : (1e3 * metres).toFixed(1) + " mm";
  }

  function show(next) {
    state = next;
    play.textContent = state.playing ? "Pause" : "Play";
    $("time").textContent = state.t_s.toFixed(2) + " / " + state.duration_s.toFixed(2) + " s";
    if (!dragging) seek.value = state.waiting ? state.target_s : state.t_s;
    speed.value = String(state.speed);
    const logged = state.logged;
    axis("x", logged.axes[0]);
    axis("y", logged.axes[1]);
    axis("twist", logged.axes[2]);
    for (const button of ["mode", "open", "close"]) {
      $("button-" + button).classList.toggle("held", logged.buttons.includes(button));
    }
    $("logged-present").textContent = logged.present ? "in use" : "nobody at the stick";
    $("logged-mode").textContent = logged.mode;
    $("logged-gripper").textContent = (logged.gripper_command >= 0.5 ? "closed" : "open") +
      " (closure " + Math.round(100 * Math.min(1, Math.max(0, logged.gripper))) + " %)";
    $("logged-success").textContent = logged.success ? "yes" : "not yet";
    const done = Math.round((100 * state.simulated) / state.ticks);
    const agreement = "The re-simulated pinch point is at most " + distance(state.max_error_m) +
      " from the logged one over the " + state.simulated + " ticks re-simulated (" +
      distance(state.error_m) + " here).";
    $("agreement").textContent = root.hasAttribute("data-demo")
      ? agreement + " The log was made up (a demo study), so the replay does not follow it."
      : agreement;
    if (state.failed) status.textContent = "The re-simulation stopped early: " + state.failed;
    else if (state.waiting) status.textContent = "Re-simulating up to the playhead: " + done + " % done.";
    else if (!state.finished) status.textContent = "Re-simulated " + done + " % of the trial so far.";
    else status.textContent = state.playing ? "Playing at " + state.speed + "×." : "Paused.";
  }

  play.addEventListener("click", () => control({ action: state && state.playing ? "pause" : "play" }));
  seek.addEventListener("pointerdown", () => { dragging = true; });
  seek.addEventListener("change", () => {
    dragging = false;
    control({ action: "seek", t_s: Number(seek.value) });
  });
  speed.addEventListener("change", () => control({ action: "speed", speed: Number(speed.value) }));
  $("events").addEventListener("click", (event) => {
    const target = event.target.closest("button[data-t]");
    if (target) control({ action: "seek", t_s: Number(target.dataset.t) });
  });
  window.addEventListener("pagehide", () => {
    stopped = true;
    if (playback) fetch(playback.state_url, { method: "DELETE", headers, keepalive: true });
  });
  start();
})();
