// The joystick check page: raw and mapped input, and the mapping editor.
//
// The form always shows the mapping in use: the saved one, else the preset for the
// gamepad seen (a standard gamepad gets the standard preset), so that editing one
// field changes that field only.
"use strict";

(() => {
  const form = document.getElementById("mapping");
  const out = (id, value) => (document.getElementById(id).textContent = value);
  const AXES = ["x", "y", "twist"];
  const BUTTONS = ["mode", "open", "close"];
  const { PRESETS, presetName, firstGamepad } = PointAndGoInput;
  let shownFor = null; // the gamepad id the preset on show was chosen for
  let edited = false; // the participant has changed the form since it was last shown

  const input = new PointAndGoInput.Input((sample) => {
    AXES.forEach((axis, i) => out(`out-${axis}`, sample.axes[i].toFixed(2)));
    out("out-buttons", sample.buttons.join(", ") || "-");
    const pad = firstGamepad();
    if (pad) {
      out("device", `${pad.id} (mapping: ${pad.mapping || "none"})`);
      const pressed = pad.buttons.map((b, i) => (b.pressed ? i : null)).filter((i) => i !== null);
      out("raw", `axes: ${pad.axes.map((a) => a.toFixed(2)).join("  ")}\npressed: ${pressed.join(", ") || "-"}`);
      if (!input.mapping && !edited && shownFor !== pad.id) showInUse(pad);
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
      form[`${axis}-index`].value = mapping.axes[axis][0];
      // Both presets already turn the browser's y (toward the user +) into forward +.
      form[`${axis}-invert`].checked = mapping.axes[axis][1] !== PRESETS["flight-stick"].axes[axis][1];
    }
    for (const button of BUTTONS) form[button].value = mapping.buttons[button];
    const [ccw, cw] = mapping.twistButtons || ["", ""];
    form["twist-ccw"].value = ccw;
    form["twist-cw"].value = cw;
    edited = false;
  }

  // The mapping the form says, or null (and what is wrong, on the page) if it cannot be used.
  function read() {
    const number = (name) => (form[name].value === "" ? NaN : Number(form[name].value));
    const axes = {};
    for (const axis of AXES) {
      const sign = PRESETS["flight-stick"].axes[axis][1] * (form[`${axis}-invert`].checked ? -1 : 1);
      axes[axis] = [number(`${axis}-index`), sign];
    }
    const buttons = Object.fromEntries(BUTTONS.map((b) => [b, number(b)]));
    const [ccw, cw] = [form["twist-ccw"].value, form["twist-cw"].value];
    const twistButtons = ccw === "" && cw === "" ? null : [number("twist-ccw"), number("twist-cw")];
    const mapping = { axes, buttons, twistButtons, deadZone: number("deadZone") };
    const problems = PointAndGoInput.mappingProblems(mapping);
    out("problems", problems.length ? `Not used yet: ${problems.join("; ")}.` : "");
    return problems.length ? null : mapping;
  }

  // A change is tried at once, and saved only on Save.
  form.preset.addEventListener("change", () => {
    show(PRESETS[form.preset.value]);
    input.mapping = read();
  });
  form.addEventListener("input", (event) => {
    if (event.target === form.preset) return; // its change event shows the whole preset
    edited = true;
    const mapping = read();
    if (mapping) input.mapping = mapping; // until it can be used, the last good one stays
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
  showInUse(firstGamepad());
})();
