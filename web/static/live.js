// A live session's page: input goes to the server's websocket, the HUD comes back.
//
// The page also watches its own input rate. A slow 3D view starves the page's script
// (in a browser that composites in software, each frame of the view is read back on
// the page's thread, which waits for the drawing), and a page that sends input a few
// times a second cannot drive the arm; below SLOW_SEND_HZ for more than SLOW_FOR_MS
// the page says so and lowers what the view costs, a step at a time. It reports its
// rate to the server about once a second ({"type": "client"}), so that a trial can be
// flagged later. The tab keeps the step it came to, for the participant: their next
// page (a study's next trial) starts there, rather than starve again (input the arm
// cannot follow, in the measured time) and reload its view mid-trial.
//
// A study trial's clock starts when the participant can see the scene: once the 3D view
// has drawn its first frames the page says so ({"type": "view_shown"}, again after a
// reconnection: the server starts the clock once), and sends no input before.
//
// The HUD says only what the page knows. No new state for more than STALE_MS (none
// arrives, or the same one again: the session does not answer) and it stops saying
// "connected" and "following the input"; at the run's end it says the run has ended,
// with the time it ended at, not the last clock it saw. After a mode switch, while the
// new mode waits for the stick to be let go (waits_for_neutral), it says so.
"use strict";

(() => {
  const root = document.querySelector(".live");
  const inputUrl = new URL(root.dataset.inputUrl, window.location.href);
  inputUrl.protocol = inputUrl.protocol === "https:" ? "wss:" : "ws:";
  const hud = (id) => document.getElementById(id);
  // A HUD field's text, written only when it changes (web/static/text.js).
  const setText = (id, text) => PointAndGoText.write(hud(id), text);
  const { WAITING_FOR_VIEW, WAITING_FOR_NEUTRAL, heldBackWords } = PointAndGoHudWords;
  const { timeWords, endedTime, gripperWords, progressWords } = PointAndGoHudWords;
  const view = document.getElementById("view");
  const study = root.dataset.study !== undefined;
  let viewShown = !study; // a study page sends input once its view has drawn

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
  const LAST_MINUTE_S = 60; // a trial with a time limit announces its last minute
  // The HUD state comes ten times a second (server/webapp/routes/input_socket.py); none
  // new for this long is said. A check that itself runs this late says nothing: the page
  // was stalled, and states may wait unread.
  const STALE_MS = 1000;
  const STALE_CHECK_MS = 250;
  const staleWords = (s) => `Nothing new has come from the robot for ${s} s: what you see may be out of date. Waiting for it…`;

  // In the tab's sessionStorage, per participant (their API's address: a lab's tab used by
  // the next participant starts afresh), the sandbox's pages apart.
  const participantApi = (document.getElementById("main") || { dataset: {} }).dataset.api;
  const VIEW_STEP_KEY = `pointandgo-view-step:${study && participantApi ? participantApi : "sandbox"}`;

  let socket = null;
  let ended = false;
  let viewStep = rememberedViewStep();
  if (VIEW_STEPS[viewStep].pixelRatio !== 1) {
    view.dataset.src = withPixelRatio(view.dataset.src, VIEW_STEPS[viewStep].pixelRatio);
  }
  let lastHud = null;
  let freshAt = null; // when the last new state came [ms, performance.now()]
  let staleNotice = null; // the notice the HUD shows while no new state comes
  let over = false; // the run has ended: its time stays where it ended

  function announce(text) {
    hud("hud-announce").textContent = text; // each time, the same words too: said again
  }

  // The notices below the HUD, a line for each kind that has one, in this order; each is
  // set and cleared by what raised it, so that one never hides another (a gamepad gone
  // while the view is slow: both are said). Once the session has gone, only its end is.
  const NOTICE_KINDS = ["ended", "connection", "stale", "gamepad", "speed"];
  const notices = new Map();
  function setNotice(kind, text) {
    if (kind === "ended") notices.clear();
    else if (ended) return;
    if (text) notices.set(kind, text);
    else notices.delete(kind);
    const element = hud("hud-notice");
    const shown = NOTICE_KINDS.filter((k) => notices.has(k)).map((k) => notices.get(k));
    const now = [...element.children].map((line) => line.textContent);
    if (shown.length === now.length && shown.every((text, i) => text === now[i])) return; // (see setText)
    const lines = shown.map((text) =>
      Object.assign(document.createElement("span"), { className: "notice-line", textContent: text }),
    );
    element.replaceChildren(...lines);
    element.hidden = lines.length === 0;
  }

  function connect() {
    socket = new WebSocket(inputUrl);
    setText("hud-connection", "connecting");
    socket.onopen = () => {
      freshAt = performance.now();
      setText("hud-connection", "connected");
      setNotice("connection", null);
      if (study && viewShown) send({ type: "view_shown" }); // said before this socket opened
    };
    socket.onclose = (event) => {
      if (event.code in SESSION_GONE) {
        ended = true;
        const reason = event.reason || SESSION_GONE[event.code];
        setText("hud-connection", "ended");
        clearStale();
        if (event.code === 4409) setText("hud-robot", "driven from another page");
        else showOver(lastHud && lastHud.trial_over ? lastHud.outcome : null, "stopped");
        if (hud("reset")) hud("reset").disabled = true;
        // A page that says it itself (a study trial's) cancels the event: said once.
        const ending = new CustomEvent("pointandgo:ended", { cancelable: true, detail: { code: event.code, reason } });
        if (window.dispatchEvent(ending)) {
          setNotice("ended", reason);
          announce(reason);
        } else setNotice("ended", null);
        return; // nothing to reconnect to
      }
      clearStale();
      setText("hud-connection", "reconnecting");
      setText("hud-robot", "stopped: reconnecting");
      setNotice("connection", CONNECTION_LOST);
      setTimeout(connect, 1000);
    };
    socket.onmessage = (event) => {
      const message = JSON.parse(event.data);
      if (message.type === "hud") {
        if (!lastHud || message.t !== lastHud.t || message.trial !== lastHud.trial) {
          freshAt = performance.now();
          if (staleNotice) {
            clearStale();
            setText("hud-connection", "connected");
            announce("The robot answers again.");
          }
        }
        loadView();
        showHud(message);
      } else if (message.type === "error") console.error("the server refused a message:", message.detail);
    };
  }

  // The 3D view loads only once the socket is open and the session runs (its first
  // state has come): a full-detail view took a minute to load on a slow computer, and
  // while it loads it starves this page's script. The server counts the page as there
  // from its socket's opening, so a slow view never makes a trial's page "away"; a
  // session that has ended loads no view at all (the page says why).
  function loadView() {
    for (const frame of document.querySelectorAll(".views iframe[data-src]")) {
      if (!frame.getAttribute("src")) frame.src = frame.dataset.src;
    }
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
    setText("hud-mode", message.mode ?? "-"); // a study trial of SCL says none
    setText("hud-switches", message.mode_switches);
    if (!over) setText("hud-time", timeWords(message.t, message.time_limit_s));
    setText("hud-success", message.success ? "done" : "not done");
    setText("hud-gripper", gripperWords(message, before));
    setText("hud-progress", progressWords(message.progress || {}));
    if (message.trial_over) showOver(message.outcome, "holding still", message);
    else if (message.started === false && !staleNotice) setText("hud-robot", WAITING_FOR_VIEW);
    else if (!staleNotice && !over) {
      setText(
        "hud-robot",
        message.input_stale
          ? "stopped: no input is reaching it"
          : message.waits_for_neutral
            ? WAITING_FOR_NEUTRAL
            : message.held_back_by
              ? heldBackWords(message.held_back_by)
              : "following the input",
      );
    }
    const rtf = message.real_time_factor;
    setText(
      "hud-speed",
      typeof rtf === "number"
        ? `${Math.round(rtf * 100)} % of real time${rtf < 0.9 ? " (the server is busy: the arm is slower)" : ""}`
        : "-",
    );
    if (message.instruction) setText("instruction", message.instruction);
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
    glance();
  }

  // The run is over (its state says so, or its socket closed for good: the state that
  // said so may not have come): the robot words, and the time it ended at once, from
  // ``last``, the state that first said it (else the last one seen).
  function showOver(outcome, robot, last = lastHud) {
    setText("hud-robot", `${robot}: this run has ended`);
    if (!over && last) setText("hud-time", endedTime(last, outcome ?? (last.success ? "success" : null)));
    over = true;
    glance();
  }

  // No new state for more than STALE_MS while the socket is open: said in the HUD, its
  // notice, and once aloud, until a new state comes (or the socket closes).
  let lastCheck = performance.now();
  let quietChecks = 0; // checks in a row that found nothing new for STALE_MS
  function checkFresh() {
    const now = performance.now();
    const late = now - lastCheck > STALE_MS;
    lastCheck = now;
    const open = socket && socket.readyState === WebSocket.OPEN;
    if (!open || over || ended || freshAt === null || now - freshAt <= STALE_MS) {
      quietChecks = 0;
      return;
    }
    // Said at the second check in a row that comes on time: states that came while the
    // page was busy are read between the two.
    quietChecks = late ? 0 : quietChecks + 1;
    if (quietChecks < 2) return;
    const seconds = Math.floor((now - freshAt) / 1000);
    if (!staleNotice) announce(staleWords(seconds));
    staleNotice = staleWords(seconds);
    setNotice("stale", staleNotice);
    setText("hud-connection", `open, but nothing new for ${seconds} s`);
    setText("hud-robot", `not known: nothing new for ${seconds} s`);
    glance();
  }

  function clearStale() {
    setNotice("stale", null);
    staleNotice = null;
  }

  // The time, the mode and the gripper at a glance, over the view where the HUD is
  // below it (a narrow screen, 200 % zoom: web/static/app.css); hidden from screen
  // readers, which have the HUD's own rows.
  function glance() {
    const parts = [];
    if (staleNotice) parts.push("Nothing new from the robot");
    parts.push(hud("hud-time").textContent);
    if (!oneMode) parts.push(hud("hud-mode").textContent);
    parts.push(`gripper ${hud("hud-gripper").textContent}`);
    if (parts.join(" · ") === hud("hud-glance").textContent) return; // as it is (see setText)
    hud("hud-glance").replaceChildren(
      ...parts.map((text, i) => Object.assign(document.createElement("span"), { textContent: `${i ? " · " : ""}${text}` })),
    );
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
    if (!socket || socket.readyState !== WebSocket.OPEN || ended || document.hidden || !viewShown) {
      slowMs = 0; // a hidden page is throttled by the browser, not slow; one whose view is not drawn sends nothing
      lastSend = null;
      if (!viewShown) loadingSince = now;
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
        "speed",
        `This browser is still too slow: it sends the stick ${perSecond(sendHz)} ` +
          `(${SLOW_SEND_HZ} are needed), so the arm may stop and start. ` +
          "A computer with graphics acceleration, or fewer other programs, helps.",
      );
    } else if (viewStep > 0 && measured && sendHz >= SLOW_SEND_HZ) {
      setNotice("speed", `The 3D view is drawn with less detail, so that the stick keeps up (${perSecond(sendHz)}).`);
    }
    const views = window.PointAndGoViewLayout; // the two views' layout (web/static/view-layout.js)
    const layout = views ? { layout: views.layout() } : {};
    send({ type: "client", send_hz: Math.round(sendHz * 10) / 10, view_reduced: viewStep > 0, ...layout });
  }

  function rememberedViewStep() {
    let step = 0;
    try {
      step = Number(window.sessionStorage.getItem(VIEW_STEP_KEY));
    } catch {} // storage refused (a browser's privacy setting): full detail first
    return Number.isInteger(step) ? Math.min(Math.max(step, 0), VIEW_STEPS.length - 1) : 0;
  }

  // The view's address with viser's fixedDpr: it draws that fraction of the pixels.
  function withPixelRatio(src, pixelRatio) {
    const url = new URL(src, window.location.href);
    url.searchParams.set("fixedDpr", String(pixelRatio * (window.devicePixelRatio || 1)));
    return url.toString();
  }

  function lowerView(sendHz, now) {
    viewStep += 1;
    slowMs = 0;
    window.pointandgoLive.viewStep = viewStep;
    try {
      window.sessionStorage.setItem(VIEW_STEP_KEY, String(viewStep));
    } catch {} // not kept: the next page starts at full detail
    const text =
      `This browser draws the 3D view too slowly: it sent the stick only ${perSecond(sendHz)} ` +
      `(${SLOW_SEND_HZ} are needed). The view is now drawn with less detail.`;
    setNotice("speed", text);
    announce(text);
    const { pixelRatio, frames } = VIEW_STEPS[viewStep];
    if (pixelRatio === VIEW_STEPS[viewStep - 1].pixelRatio) {
      PointAndGoViewFrames.capFrames(view.contentWindow, frames);
      quietUntil = now + CAP_SETTLE_MS;
      return;
    }
    loadingSince = now;
    view.dataset.src = withPixelRatio(view.dataset.src, pixelRatio);
    // In place of the view, not after it: a new src would add an entry to the browser's
    // history, and Back would reload the full-detail view instead of leaving the page.
    view.contentWindow.location.replace(view.dataset.src); // its load event caps its frames
  }

  // ---- input ----

  const GAMEPAD_GONE =
    "Your joystick or gamepad is no longer seen: plug it in again, or press one of its buttons. " +
    "The keyboard still works.";

  // A gamepad that goes away mid-run is said: for many participants it is the only way to drive.
  function sourceChanged(before, now) {
    if (before === "gamepad" && now === "keyboard") {
      setNotice("gamepad", GAMEPAD_GONE);
      announce(GAMEPAD_GONE);
    } else if (before === "keyboard" && now === "gamepad" && notices.has("gamepad")) {
      setNotice("gamepad", null);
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
    setText("hud-input", source === "gamepad" ? input.gamepadName : "keyboard");
    if (source !== lastSource) sourceChanged(lastSource, source);
    lastSource = source;
    if (!ended && viewShown && send({ type: "input", axes: sample.axes, buttons: sample.buttons })) {
      const now = performance.now();
      if (lastSend !== null) longestPause = Math.max(longestPause, now - lastSend);
      lastSend = now;
      sends += 1;
    }
  }, { mapping, claimKeys: true });
  window.pointandgoInput = input; // for tests and the curious
  window.pointandgoLive = { sendHz: null, viewStep, hud: null };

  // Once per page the view loads (each reload of it too): its keys, its notices (a study
  // participant is told what matters in the HUD, in words for them, not by viser), its
  // frame cap (web/static/view-frames.js).
  PointAndGoViewFrames.eachView(view, (frame) => {
    input.listenTo(frame); // the 3D view's key presses count too
    if (study) PointAndGoViewFrames.hideNotices(frame);
    const { frames } = VIEW_STEPS[viewStep];
    if (frames) PointAndGoViewFrames.capFrames(frame, frames);
    if (study && !viewShown) {
      PointAndGoViewFrames.whenDrawn(frame, () => {
        viewShown = true;
        send({ type: "view_shown" }); // else said when the socket opens
      });
    }
  });

  if (hud("reset")) hud("reset").addEventListener("click", () => send({ type: "reset" }));
  showKeys(input.mappingFor(PointAndGoInput.firstGamepad()));
  setInterval(report, REPORT_MS);
  setInterval(checkFresh, STALE_CHECK_MS);
  connect();
})();
