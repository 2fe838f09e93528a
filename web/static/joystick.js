// The joystick check page: raw and mapped input, and the mapping editor.
"use strict";

(() => {
  const form = document.getElementById("mapping");
  const out = (id, value) => (document.getElementById(id).textContent = value);
  const AXES = ["x", "y", "twist"];
  const BUTTONS = ["mode", "open", "close"];

  const input = new PointAndGoInput.Input((sample) => {
    AXES.forEach((axis, i) => out(`out-${axis}`, sample.axes[i].toFixed(2)));
    out("out-buttons", sample.buttons.join(", ") || "-");
    const pad = Array.from(navigator.getGamepads ? navigator.getGamepads() : []).find(Boolean);
    if (pad) {
      out("device", `${pad.id} (mapping: ${pad.mapping || "none"})`);
      const pressed = pad.buttons.map((b, i) => (b.pressed ? i : null)).filter((i) => i !== null);
      out("raw", `axes: ${pad.axes.map((a) => a.toFixed(2)).join("  ")}\npressed: ${pressed.join(", ") || "-"}`);
    }
  });
  window.pointandgoInput = input;

  function show(mapping) {
    form.deadZone.value = mapping.deadZone;
    for (const axis of AXES) {
      form[`${axis}-index`].value = mapping.axes[axis][0];
      // The presets already turn the browser's y (toward the user +) into forward +.
      form[`${axis}-invert`].checked = mapping.axes[axis][1] !== PointAndGoInput.PRESETS["flight-stick"].axes[axis][1];
    }
    for (const button of BUTTONS) form[button].value = mapping.buttons[button];
    const [ccw, cw] = mapping.twistButtons || ["", ""];
    form["twist-ccw"].value = ccw;
    form["twist-cw"].value = cw;
  }

  function read() {
    const base = PointAndGoInput.PRESETS[form.preset.value];
    const axes = {};
    for (const axis of AXES) {
      const sign = base.axes[axis][1] * (form[`${axis}-invert`].checked ? -1 : 1);
      axes[axis] = [Number(form[`${axis}-index`].value), sign];
    }
    const buttons = Object.fromEntries(BUTTONS.map((b) => [b, Number(form[b].value)]));
    const deadZone = Math.min(0.9, Math.max(0, Number(form.deadZone.value)));
    const [ccw, cw] = [form["twist-ccw"].value, form["twist-cw"].value];
    const twistButtons = ccw !== "" && cw !== "" ? [Number(ccw), Number(cw)] : null;
    return { axes, buttons, twistButtons, deadZone };
  }

  form.preset.addEventListener("change", () => show(PointAndGoInput.PRESETS[form.preset.value]));
  form.addEventListener("input", () => (input.mapping = read()));
  form.addEventListener("submit", (event) => {
    event.preventDefault();
    input.saveMapping(read());
    out("saved", "saved");
  });
  document.getElementById("forget").addEventListener("click", () => {
    input.forgetMapping();
    show(PointAndGoInput.PRESETS[form.preset.value]);
    out("saved", "using the preset");
  });
  show(input.mapping || PointAndGoInput.PRESETS["flight-stick"]);
})();
