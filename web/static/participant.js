// A study participant's pages: each step's form is posted to the participant's JSON
// API (/api/p/{token}/steps/{key}), then the page reloads into the next step. A
// trial step's Start (a tutorial's "Try it") posts /api/p/{token}/trial; while the
// trial runs the page asks the API how it stands, and says when it has ended.
//
// Errors are said in words beside the control they are about (each group's
// #error-<field>, which the group points to with aria-describedby), the rest beside
// the button; nothing is sent while a required answer is missing.
//
// The answers given so far are a draft kept in this tab until the submit (a reload
// keeps them); each step has an entry in the browser's history, and Back to a step
// that is done stays on the current one, saying so; during a trial, Back asks first
// (docs/study.md, "Back, reloads and drafts").
"use strict";

(() => {
  const main = document.getElementById("main");
  const api = main.dataset.api;
  const key = main.dataset.key;
  const kind = main.dataset.kind;
  const number = Number(main.dataset.number);
  const TRIAL_POLL_MS = 1000;
  const SOCKET_GRACE_MS = 3000; // a run's socket closes within this of its result being stored
  const RETRY_WORDS = "The server could not be reached. Check the connection and try again.";
  // Every step starts at its top: a reload into the next step (or into a started
  // trial) must not keep the scroll position of the one before.
  history.scrollRestoration = "manual";

  const say = (id, text) => {
    const place = document.getElementById(id);
    if (place) place.textContent = text;
    return place;
  };

  async function call(method, path, body) {
    let response;
    try {
      response = await fetch(`${api}${path}`, {
        method,
        headers: body === undefined ? {} : { "content-type": "application/json" },
        body: body === undefined ? undefined : JSON.stringify(body),
      });
    } catch {
      return { ok: false, status: 0, detail: RETRY_WORDS };
    }
    const payload = await response.json().catch(() => ({}));
    return { ok: response.ok, status: response.status, detail: payload.detail, payload };
  }

  // ---- the browser's history: an entry per step ----

  // Each step's entry is made as the participant goes on to it (goOn: pushed, then
  // the page reloads into it). The server holds the one current step, and a step that
  // is done is not done again (its answers are stored once; a trial run again would be
  // another attempt): Back to an earlier step's entry shows the current step, and says
  // the earlier one is done. Its answers are not shown again, so that they cannot
  // colour the next ones.
  const entry = (step, at) => ({ pointandgo: api, key: step, number: at });
  const BACK_NOTICE = (at) =>
    `Step ${at} is done, and what you did there is saved: a step that is done is not done again. ` +
    "The study goes on from here.";

  function sayBack(state) {
    let notice = document.getElementById("back-notice");
    const earlier = state && state.pointandgo === api && state.key !== key && state.number < number;
    if (!earlier) {
      if (notice) notice.remove();
      return;
    }
    if (!notice) {
      notice = document.createElement("p");
      notice.id = "back-notice";
      notice.className = "notice";
      notice.setAttribute("role", "status");
      main.prepend(notice);
    }
    notice.textContent = BACK_NOTICE(state.number);
  }

  const arrived = history.state;
  if (!arrived || arrived.pointandgo !== api || (arrived.key !== key && !(arrived.number < number))) {
    history.replaceState(entry(key, number), ""); // the first page in this tab, or a step the server moved to
  } else {
    sayBack(arrived);
  }
  window.addEventListener("popstate", (event) => sayBack(event.state));

  // On to the participant's next step (``view``, the API's answer; else asked for):
  // its own history entry, then the page of it.
  let leaving = false; // a step is being sent, or the page loads again: the watches wait
  async function goOn(view) {
    leaving = true;
    const next = view || (await call("GET", "")).payload;
    if (next && next.step && next.step.key !== key) history.pushState(entry(next.step.key, next.number), "");
    window.location.reload();
  }

  // ---- a draft of the answers ----

  // The marks and answers given so far, kept in this tab (sessionStorage) under the
  // participant's link and the step, so that a reload keeps them. Nothing reaches the
  // server before the submit, and the draft goes once the step is done. Closing the
  // tab forgets it: on a shared computer, nothing is left for the next person.
  const draftName = `pointandgo-draft:${api}:${key}`;

  function saveDraft(form) {
    const marks = {};
    for (const field of form.elements) {
      if (field.type === "radio" && field.checked) marks[`radio:${field.name}`] = field.value;
      else if (field.type !== "radio" && field.id && "value" in field && field.type !== "submit") {
        marks[`id:${field.id}`] = field.value;
      }
    }
    try {
      sessionStorage.setItem(draftName, JSON.stringify(marks));
    } catch {
      // storage off or full: the page works without a draft
    }
  }

  function restoreDraft(form) {
    let marks = null;
    try {
      marks = JSON.parse(sessionStorage.getItem(draftName));
    } catch {
      return;
    }
    for (const [where, value] of Object.entries(marks || {})) {
      const [how, name] = [where.slice(0, where.indexOf(":")), where.slice(where.indexOf(":") + 1)];
      const field =
        how === "radio"
          ? [...form.querySelectorAll("input[type=radio]")].find((radio) => radio.name === name && radio.value === value)
          : form.querySelector(`[id="${CSS.escape(name)}"]`);
      if (!field) continue;
      if (how === "radio") field.checked = true;
      else field.value = value;
    }
  }

  function forgetDraft() {
    try {
      sessionStorage.removeItem(draftName);
    } catch {
      // nothing kept
    }
  }

  // ---- the body of each step kind ----

  const checked = (form, name) => form.querySelector(`input[name="${name}"]:checked`);

  function ratings(form) {
    const answers = {};
    const missing = [];
    for (const group of form.querySelectorAll("fieldset[data-field]")) {
      const name = group.dataset.field;
      const choice = checked(form, name);
      if (choice) answers[name] = Number(choice.value);
      else missing.push([name, `Please choose a mark for "${group.querySelector(".item-title").textContent}".`]);
    }
    return { body: answers, missing };
  }

  const BODIES = {
    consent: (form) =>
      form.consent.checked
        ? { body: { consent: true } }
        : { missing: [["consent", "To take part, please tick the box to say you agree."]] },
    about_you: (form) => {
      const body = {};
      for (const field of form.querySelectorAll("input, select")) {
        if (field.value === "") continue;
        body[field.name] = field.type === "number" ? Number(field.value) : field.value;
      }
      const age = form.age;
      const years = Number(age.value);
      if (age.validity.badInput || (age.value !== "" && !(Number.isInteger(years) && years >= age.min && years <= age.max))) {
        return { missing: [["age", `Please type your age as a whole number of years, from ${age.min} to ${age.max}, or leave it empty.`]] };
      }
      return { body };
    },
    joystick: (form) => {
      const mapping = window.pointandgoMapping();
      if (mapping === undefined) return { missing: [["form", "The mapping above cannot be used yet: see what it says."]] };
      const { PRESETS, presetName, firstGamepad, unboundControls } = PointAndGoInput;
      const unbound = unboundControls(mapping || PRESETS[presetName(firstGamepad())]);
      if (unbound.length && form.dataset.warned !== unbound.join()) {
        form.dataset.warned = unbound.join(); // said once: Continue again goes on without them
        const names = unbound.map((name) => document.getElementById(`name-${name}`).textContent.toLowerCase());
        return { missing: [["form", `Nothing is set for: ${names.join(", ")}. Add an input for each with its "Add" button, or press Continue again to go on without them.`]] };
      }
      return { body: { mapping } };
    },
    tlx: ratings,
    likert: ratings,
    ranking: (form) => {
      const order = [...form.querySelectorAll("select[name=order]")].map((select) => select.value);
      if (order.some((label) => label === "")) return { missing: [["order", "Please choose a system for every place."]] };
      if (new Set(order).size !== order.length) return { missing: [["order", "Each system goes in one place only."]] };
      return { body: { order } };
    },
    preference: (form) => {
      const choice = checked(form, "choice");
      return choice ? { body: { choice: choice.value } } : { missing: [["choice", "Please choose a system."]] };
    },
  };

  function clearErrors(form) {
    for (const place of form.querySelectorAll(".problems")) place.textContent = "";
    for (const field of form.querySelectorAll("[aria-invalid]")) field.removeAttribute("aria-invalid");
  }

  // Each problem beside its control, the first one focused.
  function showProblems(form, problems) {
    let first = null;
    for (const [field, words] of problems) {
      const place = (field !== "form" && say(`error-${field}`, words)) || say("form-error", words);
      const group = form.querySelector(`[data-field="${field}"]`);
      const control = group ? group.querySelector("input, select") : null;
      if (control) control.setAttribute("aria-invalid", "true");
      first = first || control || place;
    }
    if (first) first.focus();
  }

  // The server's one line split back onto the controls it names ("mental: Field
  // required; effort: ..."), each without its field's name, which the control shows; an
  // answer's "valid: ..." stays with its problem. What names no control goes beside the button.
  function serverProblems(form, detail) {
    const fields = new Set([...form.querySelectorAll("[data-field]")].map((group) => group.dataset.field));
    const problems = [];
    for (const part of String(detail || "That could not be saved.").split("; ")) {
      if (part.startsWith("valid: ") && problems.length) {
        problems[problems.length - 1][1] += `. It can be ${part.slice("valid: ".length)}.`;
        continue;
      }
      const colon = part.indexOf(": ");
      const field = colon < 0 ? null : part.slice(0, colon).split(".").find((name) => fields.has(name));
      problems.push(field ? [field, part.slice(colon + 2)] : ["form", part]);
    }
    return problems;
  }

  const DRAFTED = new Set(["about_you", "tlx", "likert", "ranking", "preference"]);
  const form = document.getElementById("step-form");
  if (form && DRAFTED.has(kind)) {
    restoreDraft(form);
    form.addEventListener("change", () => saveDraft(form));
    form.addEventListener("input", () => saveDraft(form));
  }
  if (form) {
    form.addEventListener("submit", async (event) => {
      event.preventDefault();
      clearErrors(form);
      const { body = {}, missing = [] } = (BODIES[kind] || (() => ({})))(form);
      if (missing.length) {
        showProblems(form, missing);
        return;
      }
      const button = form.querySelector("button[type=submit]");
      button.disabled = true;
      leaving = true; // Continue ends a tutorial's practice: that is no cut-off
      const answer = await call("POST", `/steps/${encodeURIComponent(key)}`, body);
      if (answer.ok || answer.status === 409) {
        forgetDraft(); // stored, or done already
        goOn(answer.ok ? answer.payload : null); // 409: another tab went on meanwhile; show where things are
        return;
      }
      leaving = false;
      button.disabled = false;
      showProblems(form, serverProblems(form, answer.detail));
    });
  }

  // ---- trials ----

  // Without WebGL the 3D view stays blank: said before Start, which stays off.
  const NO_WEBGL =
    "This browser cannot draw the 3D view (WebGL is off or missing). Please open this link in another " +
    "browser, or turn on hardware acceleration in this one's settings, then reload this page.";
  const canDraw = () => {
    const canvas = document.createElement("canvas");
    return Boolean(canvas.getContext("webgl2") || canvas.getContext("webgl"));
  };

  const start = document.getElementById("start-trial");
  if (start && !canDraw()) {
    start.disabled = true;
    say("start-error", NO_WEBGL);
  } else if (start) {
    start.addEventListener("click", async () => {
      start.disabled = true;
      say("start-error", "Starting…");
      const answer = await call("POST", "/trial");
      if (answer.ok) {
        window.location.reload();
        return;
      }
      start.disabled = false;
      say("start-error", answer.detail || RETRY_WORDS);
      start.focus();
    });
  }

  const ENDINGS = {
    success: "Task done: this run has ended.",
    timeout: "Time is up: this run has ended.",
  };
  const CUT_OFF = "This run was cut off before its end. It will start again from the beginning.";
  const LEAVE_RUN =
    "Leave this run? The arm stops while this page is away, and a run left for long is cut off: it " +
    "then starts again from the beginning. OK goes back; Cancel stays in the run.";
  const TRIAL_OVER = 4000; // the input socket's close code once the trial's result is stored

  // How a run ended, in words: the socket's reason once its result is stored (it says
  // how); else what the participant's view says now: the step still to do (the run was
  // cut off: it runs again), the next step (it ended: the last HUD may say how), or
  // the run still going on elsewhere (another page drives it: the socket's reason).
  async function endWords(event) {
    if (event && event.detail.code === TRIAL_OVER && event.detail.reason) return event.detail.reason;
    const hud = window.pointandgoLive && window.pointandgoLive.hud;
    const answer = await call("GET", "");
    if (answer.ok && answer.payload.step.key !== key) return ENDINGS[hud && hud.outcome] || "This run has ended.";
    const trial = answer.ok ? answer.payload.trial : null;
    if (trial && trial.outcome !== "running") return CUT_OFF;
    return (event && event.detail.reason) || "This run has ended.";
  }

  // A running trial is watched until it ends (its socket closes, or the API no longer
  // has it running); the page then says so, and Continue goes on to the next step.
  // Back during a run (a trial, or a tutorial's free practice) asks first: the run's
  // page gets an entry of its own (kept through a reload), and Back from it to the
  // step's entry is a question. Leaving goes back; staying puts the run's entry back.
  // (Browsers skip an entry a page made before anyone pressed a key or clicked in it:
  // the question then comes only after that.)
  let runOver = false;
  if (document.querySelector(".live")) {
    const runEntry = () => ({ ...entry(key, number), run: true });
    if (!(history.state && history.state.run)) history.pushState(runEntry(), "");
    window.addEventListener("popstate", (event) => {
      if (runOver || !event.state || event.state.run || event.state.key !== key) return;
      if (window.confirm(LEAVE_RUN)) history.back();
      else history.pushState(runEntry(), "");
    });
  }

  const ended = document.getElementById("trial-ended");
  if (ended) {
    let done = false;
    const finish = async (event) => {
      if (event) event.preventDefault(); // said here, once (not also in the HUD's notice)
      if (done) return;
      done = true;
      runOver = true;
      say("trial-ended-text", await endWords(event));
      ended.hidden = false;
      document.getElementById("continue").focus();
    };
    document.getElementById("continue").addEventListener("click", () => goOn(null));
    window.addEventListener("pointandgo:ended", finish);
    // The API can know of the end a moment before the socket closes with its reason:
    // the page gives the socket that moment before it says the end without it.
    const watch = async () => {
      const answer = await call("GET", "/trial");
      if (answer.status === 404 || (answer.ok && answer.payload.step !== key)) {
        setTimeout(() => finish(null), SOCKET_GRACE_MS);
        return;
      }
      if (!done) setTimeout(watch, TRIAL_POLL_MS);
    };
    setTimeout(watch, TRIAL_POLL_MS);
  } else if (document.querySelector(".live")) {
    // A tutorial's free practice ends by Continue, which leaves the page; one that the API
    // no longer has running was cut off (its server stopped, or the page was away too
    // long): the step's page again, which says so and offers Try it.
    const watchPractice = async () => {
      const answer = await call("GET", "/trial");
      // Only a 404: a run of another step is another tab's (a stale tab does not follow it).
      if (!leaving && answer.status === 404) {
        runOver = true;
        goOn(null);
        return;
      }
      setTimeout(watchPractice, TRIAL_POLL_MS);
    };
    setTimeout(watchPractice, TRIAL_POLL_MS);
  }
})();
