// The joystick check page: raw and mapped input, and the mapping editor.
//
// The form always shows the mapping in use: the saved one, else the preset for the
// gamepad seen (a standard gamepad gets the standard preset), so that editing one
// field changes that field only. Beside the gamepad's numbers, any key, switch,
// gamepad button or axis can be added to each control by pressing it ("Add").
"use strict";

(() => {
  const form = document.getElementById("mapping");
  const out = (id, value) => (document.getElementById(id).textContent = value);
  // What is written at every sample, written only when it changes (web/static/text.js).
  const update = (id, value) => PointAndGoText.write(document.getElementById(id), value);
  const AXES = ["x", "y", "twist"];
  const BUTTONS = ["mode", "open", "close"];
  const { PRESETS, CONTROLS, DEFAULT_INPUTS, presetName, firstGamepad, describeBinding } = PointAndGoInput;
  const LEARN_TRAVEL = 0.5; // an axis moved this far from where it rested when Add was pressed
  let shownFor = null; // the gamepad id the preset on show was chosen for
  let edited = false; // the participant has changed the form since it was last shown
  let inputs = structuredClone(DEFAULT_INPUTS); // the form's keys, switches and other inputs
  let learning = null; // {control, axes, pressed}: waiting for the input to add to control

  const input = new PointAndGoInput.Input((sample) => {
    AXES.forEach((axis, i) => update(`out-${axis}`, sample.axes[i].toFixed(2)));
    update("out-buttons", sample.buttons.join(", ") || "-");
    const pad = firstGamepad();
    if (pad) {
      update("device", `${pad.id} (mapping: ${pad.mapping || "none"})`);
      const pressed = pad.buttons.map((b, i) => (b.pressed ? i : null)).filter((i) => i !== null);
      update("raw", `axes: ${pad.axes.map((a) => a.toFixed(2)).join("  ")}\npressed: ${pressed.join(", ") || "-"}`);
      if (!input.mapping && !edited && !learning && shownFor !== pad.id) showInUse(pad);
      if (learning) learnFromGamepad(pad);
    }
  });
  window.pointandgoInput = input;

  // The mapping the page uses now, in the form, with the preset it comes from.
  function showInUse(pad) {
    shownFor = pad ? pad.id : null;
    if (input.mapping) {
      show(input.mapping);
      out("in-use", "In use: the mapping saved in this browser.");
      return;
    }
    const name = presetName(pad);
    form.preset.value = name;
    show(PRESETS[name]);
    const label = form.preset.selectedOptions[0].textContent;
    out("in-use", `In use: the preset "${label}"${pad ? `, for ${pad.id}` : ""}.`);
  }

  function show(mapping) {
    form.deadZone.value = mapping.deadZone;
    for (const axis of AXES) {
      const chosen = mapping.axes[axis];
      form[`${axis}-index`].value = chosen ? chosen[0] : "";
      // Both presets already turn the browser's y (toward the user +) into forward +.
      form[`${axis}-invert`].checked = Boolean(chosen) && chosen[1] !== PRESETS["flight-stick"].axes[axis][1];
    }
    for (const button of BUTTONS) form[button].value = mapping.buttons[button] ?? "";
    const [ccw, cw] = mapping.twistButtons || ["", ""];
    form["twist-ccw"].value = ccw;
    form["twist-cw"].value = cw;
    inputs = structuredClone(mapping.inputs || DEFAULT_INPUTS);
    showInputs();
    edited = false;
  }

  function showInputs() {
    for (const control of CONTROLS) {
      out(`inputs-${control}`, inputs[control].map(describeBinding).join(", ") || "none");
    }
  }

  // The mapping the form says, or null (and what is wrong, on the page) if it cannot be used.
  function read() {
    const number = (name) => (form[name].value === "" ? NaN : Number(form[name].value));
    const optional = (name) => (form[name].value === "" ? null : number(name));
    const axes = {};
    for (const axis of AXES) {
      const sign = PRESETS["flight-stick"].axes[axis][1] * (form[`${axis}-invert`].checked ? -1 : 1);
      const index = optional(`${axis}-index`);
      axes[axis] = index === null ? null : [index, sign];
    }
    const buttons = Object.fromEntries(BUTTONS.map((b) => [b, optional(b)]));
    const [ccw, cw] = [form["twist-ccw"].value, form["twist-cw"].value];
    const twistButtons = ccw === "" && cw === "" ? null : [number("twist-ccw"), number("twist-cw")];
    const mapping = { axes, buttons, twistButtons, deadZone: number("deadZone"), inputs: structuredClone(inputs) };
    const problems = PointAndGoInput.mappingProblems(mapping);
    out("problems", problems.length ? `Not used yet: ${problems.join("; ")}.` : "");
    return problems.length ? null : mapping;
  }

  function changed() {
    edited = true;
    const mapping = read();
    if (mapping) input.mapping = mapping; // until it can be used, the last good one stays
  }

  // ---- adding any input to a control by pressing it ----

  function startLearning(control, button) {
    const pad = firstGamepad();
    learning = {
      control,
      button,
      axes: pad ? pad.axes.slice() : [],
      pressed: pad ? pad.buttons.map((b) => b.pressed) : [],
    };
    const words = button.getAttribute("aria-label").replace(/^Add an input for /, "");
    out("learning", `Now press the key or switch, press the gamepad button or move the axis for ${words}. Escape cancels.`);
  }

  function learned(binding) {
    const { control, button } = learning;
    learning = null;
    const same = (b) => JSON.stringify(b) === JSON.stringify(binding);
    if (!inputs[control].some(same)) inputs[control].push(binding);
    showInputs();
    changed();
    // On its own the page keeps a mapping with Save; in a study, Continue keeps it.
    const keep = document.getElementById("step-form") ? "" : " Save to keep it.";
    out("learning", `Added ${describeBinding(binding)}.${keep}`);
    button.focus();
  }

  function learnFromGamepad(pad) {
    const button = pad.buttons.findIndex((b, i) => b.pressed && !learning.pressed[i]);
    if (button >= 0) {
      learned({ button });
      return;
    }
    const axis = pad.axes.findIndex((value, i) => Math.abs(value - (learning.axes[i] ?? 0)) > LEARN_TRAVEL);
    if (axis >= 0) learned({ axis, sign: pad.axes[axis] > (learning.axes[axis] ?? 0) ? 1 : -1 });
  }

  // Before any other listener (the input's own), so that the key only names itself.
  window.addEventListener(
    "keydown",
    (event) => {
      if (!learning || event.repeat) return;
      event.preventDefault();
      event.stopImmediatePropagation();
      if (event.code === "Escape") {
        const { button } = learning;
        learning = null;
        out("learning", "Nothing added.");
        button.focus();
        return;
      }
      if (event.code) learned({ key: event.code });
    },
    true,
  );

  form.addEventListener("click", (event) => {
    const learn = event.target.closest("[data-learn]");
    const clear = event.target.closest("[data-clear]");
    if (learn) startLearning(learn.dataset.learn, learn);
    if (clear) {
      inputs[clear.dataset.clear] = [];
      showInputs();
      changed();
      out("learning", "Cleared.");
    }
  });

  // A change is tried at once, and saved only on Save.
  form.preset.addEventListener("change", () => {
    show(PRESETS[form.preset.value]);
    input.mapping = read();
  });
  form.addEventListener("input", (event) => {
    if (event.target === form.preset) return; // its change event shows the whole preset
    changed();
  });
  form.addEventListener("submit", (event) => {
    event.preventDefault();
    const mapping = read();
    if (!mapping) {
      out("saved", "Not saved: see above.");
      return;
    }
    input.saveMapping(mapping);
    out("saved", "Saved.");
    out("in-use", "In use: the mapping saved in this browser.");
  });
  document.getElementById("forget").addEventListener("click", () => {
    input.forgetMapping();
    showInUse(firstGamepad());
    out("saved", "Using the preset.");
  });
  // For the study's joystick step: the mapping in use now (null: the preset), or
  // undefined when the form holds one that cannot be used.
  window.pointandgoMapping = () => {
    if (!edited) return input.mapping;
    return read() ?? undefined;
  };
  showInUse(firstGamepad());
})();
