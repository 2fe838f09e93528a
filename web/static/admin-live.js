// Spectating a participant's trial (web/templates/admin/spectate.html): the HUD, polled
// from the server, and the trial's 3D view, view-only (its notices hidden, its frames
// capped: web/static/view-frames.js). When the trial ends the page says how and unloads
// the view. A trial that starts while no view is loaded is shown at once (the page was
// opened to watch); one that starts while the view still shows another is offered
// ("Watch the next trial"), so that the view is never swapped under the experimenter.
// Nothing new for more than STALE_MS (no answer, or the same state again: the session
// does not answer) is said, and the participant's page and stick are then not known.
"use strict";

(function () {
  const POLL_MS = 100; // the participant's own HUD is sent at 10 Hz
  // As the participant's HUD (web/static/live.js): said at the second check in a row
  // that finds nothing new for this long; a check that itself comes this late says nothing.
  const STALE_MS = 1000;
  const STALE_CHECK_MS = 250;
  const watch = document.getElementById("watch");
  if (!watch) return;
  const view = document.getElementById("view");
  PointAndGoViewFrames.watchOnly(view);
  const idle = document.getElementById("view-idle");
  const status = document.getElementById("hud-status");
  const next = document.getElementById("watch-next");
  // A HUD field's text, written only when it changes (10 polls a second: web/static/text.js).
  const put = (name, text) => PointAndGoText.write(document.getElementById("hud-" + name), text);
  let watching = null; // the id of the trial whose view is loaded
  let offered = null; // a running trial offered, not yet watched
  let lastStatus = "";
  let left = null; // the trial whose view was closed as it ended, until its end is stored
  let seen = null; // the running trial last shown, and its time: {id, t}
  let freshAt = performance.now(); // when something new came last [ms]
  let freshAtClock = new Date(); // the same, on the wall clock: the status names it
  let quietChecks = 0;
  let lastCheck = performance.now();
  let problem = ""; // why the last poll brought nothing, in words

  function load(trialId) {
    watching = trialId;
    offered = null;
    next.hidden = true;
    view.src = watch.dataset.viewerUrl; // it connects to its own socket (the server's choice)
    view.hidden = false;
    idle.hidden = true;
  }

  // The trial watched has ended: close its view; how it ended shows once it is stored.
  function unload(hud) {
    left = watching;
    watching = null;
    view.hidden = true;
    view.src = "about:blank";
    idle.textContent = "Trial " + left + " has ended; its end is being stored.";
    idle.hidden = false;
    sayHowItEnded(hud);
  }

  function sayHowItEnded(hud) {
    if (left !== null && hud.last_ended && hud.last_ended.id === left) {
      idle.textContent = "The trial you watched has ended. " + ended(hud.last_ended);
      left = null;
    }
  }

  function say(text) {
    if (text !== lastStatus) {
      status.textContent = text;
      lastStatus = text;
    }
  }

  function seconds(value) {
    return value === null || value === undefined ? "-" : Number(value).toFixed(1) + " s";
  }

  function percent(fraction) {
    return Math.round(100 * Math.min(1, Math.max(0, fraction))) + " %";
  }

  function progress(values) {
    const parts = Object.entries(values || {}).map(([key, value]) => {
      const shown = typeof value === "number" ? Number(value.toFixed(3)) : value === true ? "yes" : value === false ? "no" : value;
      return key.replaceAll("_", " ") + ": " + shown;
    });
    return parts.length ? parts.join("; ") : "-";
  }

  function ended(last) {
    if (!last) return "None yet.";
    const time = last.completion_time_s !== null ? " in " + seconds(last.completion_time_s) : "";
    const why = last.outcome_reason ? " (" + last.outcome_reason + ")" : "";
    return "Trial " + last.id + " (" + last.step_key + "): " + last.outcome + time + why + ".";
  }

  function showTrial(trial) {
    const state = trial.state;
    put("system", trial.system);
    put("label", trial.label || "-");
    put("step", trial.step_key + " (block " + trial.block + ", " + trial.kind + " " +
      trial.index + ", attempt " + trial.attempt + ")");
    put("task", trial.task);
    put("instruction", state.instruction);
    const limit = state.time_limit_s ? " of " + seconds(state.time_limit_s) : "";
    put("time", seconds(state.t) + limit);
    put("mode", state.mode);
    put("switches", state.mode_switches);
    const grip = state.gripper_command >= 0.5 ? "closed" : "open";
    put("gripper", grip + " (closure " + percent(state.gripper) + ")");
    put("success", state.success ? "yes" : "not yet");
    put("progress", progress(state.progress));
    put("page", trial.page_connected ? "connected, driving" : "not connected");
    put("input", state.input_stale ? "nobody at the stick" : "in use");
    const rtf = state.real_time_factor;
    put("speed", typeof rtf === "number" ? `real-time factor ${rtf.toFixed(2)}` : "-");
  }

  function clearTrial() {
    for (const name of ["system", "label", "step", "task", "instruction", "time", "mode", "switches",
      "gripper", "success", "progress", "page", "input", "speed"]) put(name, "-");
  }

  function show(hud) {
    const running = hud.trial ? { id: hud.trial.id, t: hud.trial.state.t } : null;
    if (!running || !seen || running.id !== seen.id || running.t !== seen.t) {
      freshAt = performance.now();
      freshAtClock = new Date();
      quietChecks = 0;
    }
    seen = running;
    const lastEnded = document.getElementById("last-ended");
    const endedWords = ended(hud.last_ended);
    if (lastEnded.textContent !== endedWords) lastEnded.textContent = endedWords; // (see put)
    sayHowItEnded(hud);
    const trial = hud.trial;
    if (trial) showTrial(trial);
    else clearTrial();
    if (trial && trial.state.trial_over) {
      say("Trial " + trial.id + " is over (" + trial.state.outcome + "); its end is being stored.");
    } else if (trial && watching === trial.id) {
      say("Watching trial " + trial.id + " (" + trial.step_key + ") as it runs.");
    } else if (trial && watching === null && offered === null) {
      load(trial.id); // nothing is watched: watch the trial that runs
      say("Watching trial " + trial.id + " (" + trial.step_key + ") as it runs.");
    } else if (trial) {
      if (watching !== null) unload(hud);
      offered = trial.id;
      next.textContent = "Watch the next trial (" + trial.step_key + ")";
      next.hidden = false;
      say("The next trial (" + trial.step_key + ") has started.");
    } else {
      if (watching !== null) unload(hud);
      offered = null;
      next.hidden = true;
      say(hud.last_ended ? ended(hud.last_ended) + " No trial is running now." : "No trial is running now.");
    }
    if (quietChecks >= 2) showStale(); // the same state again: still nothing new
  }

  function checkFresh() {
    const now = performance.now();
    const late = now - lastCheck > STALE_MS;
    lastCheck = now;
    if (now - freshAt <= STALE_MS) {
      quietChecks = 0;
      return;
    }
    quietChecks = late ? 0 : quietChecks + 1;
    if (quietChecks >= 2) showStale();
  }

  function showStale() {
    const seconds = Math.floor((performance.now() - freshAt) / 1000);
    if (seen) {
      for (const name of ["page", "input"]) put(name, "not known: nothing new for " + seconds + " s");
    }
    // The status, a live region, keeps one sentence while nothing comes: said once.
    const since = freshAtClock.toLocaleTimeString();
    say("Nothing new has come since " + since + ": what is shown may be out of date." + (problem ? " " + problem : ""));
  }

  function sayProblem(words) {
    problem = words;
    if (quietChecks >= 2) showStale();
    else say(words);
  }

  // The participant's trial runs on another app instance than the one this page's
  // addresses name (a new trial started there): load the page again, which then names
  // it; at most once in MOVED_RELOAD_MS, should no proxy route to it.
  const MOVED_RELOAD_MS = 5000;
  // A 502: the proxy could not reach the instance this page's addresses name (it stopped);
  // the page loaded again names the one that runs the trial now, or this one once the
  // stopped one's trials are ended (docs/deployment.md). As often as a move, at most.
  const LOST = "The server that ran this trial does not answer; looking for the trial.";
  function movedAgain(words = "The trial runs on another server of this study; loading it.") {
    try {
      const last = Number(window.sessionStorage.getItem("spectate-moved-at") || 0);
      if (Date.now() - last < MOVED_RELOAD_MS) return false;
      window.sessionStorage.setItem("spectate-moved-at", String(Date.now()));
    } catch {
      return false; // storage refused: no way to keep reloads apart, so none
    }
    say(words);
    window.location.reload();
    return true;
  }

  async function poll() {
    try {
      const response = await fetch(watch.dataset.hudUrl, { credentials: "same-origin" });
      if (response.status === 401) {
        window.clearInterval(checking);
        say("You are logged out: log in again to go on watching.");
        return; // no more polling
      }
      if (response.ok) {
        problem = "";
        const hud = await response.json();
        if (hud.moved && watching === null && movedAgain()) return; // loading again
        show(hud);
      } else if (response.status === 502 && movedAgain(LOST)) {
        return; // loading again
      } else sayProblem("The server answered " + response.status + "; trying again.");
    } catch (error) {
      sayProblem("The server cannot be reached; trying again.");
    }
    window.setTimeout(poll, POLL_MS);
  }

  next.addEventListener("click", () => {
    if (offered !== null) load(offered);
  });
  const checking = window.setInterval(checkFresh, STALE_CHECK_MS);
  poll();
})();
