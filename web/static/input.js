// Joystick input for a live session: the Gamepad API, polled on every animation
// frame and at least at 60 Hz by a timer (animation frames stall when the page is
// hidden or the 3D view is slow), and the keyboard.
//
// A sample is {axes: [x, y, twist], buttons: [...]}, each axis in [-1, 1] after the
// dead zone: x tilt right +, y tilt forward (away from the user) +, twist
// counter-clockwise seen from above +. Buttons: "mode", "open", "close".
//
// A mapping says where each control comes from:
//   deadZone      fraction of full deflection read as 0 (0 .. MAX_DEAD_ZONE)
//   axes          {x, y, twist}: [gamepad axis index, sign], or null for none
//   buttons       {mode, open, close}: a gamepad button index, or null for none
//   twistButtons  [counter-clockwise, clockwise] gamepad buttons that twist at full
//                 rate, or null
//   inputs        optional (absent: DEFAULT_INPUTS, the keyboard keys): for each of
//                 CONTROLS, a list of bindings, each {key: KeyboardEvent.code},
//                 {button: index} or {axis: index, sign: 1 | -1}. A binding held
//                 deflects its stick direction fully (an axis binding: as far as the
//                 axis goes that way), or presses its button (an axis past
//                 AXIS_PRESS). So any key, gamepad button or axis can drive any
//                 control: switch interfaces and sip-and-puff devices that present
//                 themselves as keyboards or gamepads work.
// The same shape is validated on the server (server/webapp/routes/participant_api.py)
// when a participant's mapping is saved.
//
// Presses are latched, as the server's input latch does: a button pressed since the
// last sample was handed over is in the next sample even if it is already released,
// so a key that went down and up between two samples (a starved page samples
// rarely) still counts, once. The server counts a press where a button appears in a
// sample, so a button held at the last sample, released and pressed again since, is
// sent twice: first released, then held (else the press would be no press). The
// Gamepad API has no events, so a gamepad button is seen only if it is down at a poll.
"use strict";

const PointAndGoInput = (() => {
  const STORAGE_KEY = "pointandgo.mapping";
  const POLL_MS = 16; // the timer's floor: 60 Hz

  const STICK = ["x", "y", "twist"];
  const BUTTONS = ["mode", "open", "close"];
  const CONTROLS = ["x+", "x-", "y+", "y-", "twist+", "twist-", ...BUTTONS];
  // Keys that do not clash with the viewer's camera (W A S D Q E and the arrows).
  const DEFAULT_INPUTS = {
    "x+": [{ key: "KeyL" }],
    "x-": [{ key: "KeyJ" }],
    "y+": [{ key: "KeyI" }],
    "y-": [{ key: "KeyK" }],
    "twist+": [{ key: "KeyU" }],
    "twist-": [{ key: "KeyO" }],
    mode: [{ key: "KeyM" }],
    open: [{ key: "KeyV" }],
    close: [{ key: "KeyC" }],
  };

  // Presets (named on the joystick check page); the browser's y axis is + toward the user.
  const PRESETS = {
    "flight-stick": {
      axes: { x: [0, 1], y: [1, -1], twist: [2, -1] },
      buttons: { mode: 0, open: 1, close: 2 },
      twistButtons: null,
      deadZone: 0.1,
    },
    standard: {
      // the standard mapping: left stick axes 0 and 1, right stick x axis 2, bumpers 4 and 5
      axes: { x: [0, 1], y: [1, -1], twist: [2, -1] },
      buttons: { mode: 0, open: 1, close: 2 },
      twistButtons: [4, 5],
      deadZone: 0.15,
    },
  };

  // The Gamepad API reports axes in [-1, 1]; a little past that is a device's rounding,
  // far past it (or NaN) a broken reading, which must not move the arm.
  const AXIS_MAX_READING = 1.05;
  const AXIS_PRESS = 0.5; // an axis bound to a button presses it past half its travel

  function applyDeadZone(value, deadZone) {
    const magnitude = Math.abs(value);
    if (!Number.isFinite(value) || magnitude <= deadZone || magnitude > AXIS_MAX_READING) return 0;
    return Math.sign(value) * Math.min(1, (magnitude - deadZone) / (1 - deadZone));
  }

  const clamp = (value) => Math.max(-1, Math.min(1, value));

  const MAX_AXIS = 15;
  const MAX_BUTTON = 31;
  const MAX_DEAD_ZONE = 0.9;
  const MAX_BINDINGS = 8; // per control
  const KEY_CODE = /^[A-Za-z0-9]{1,32}$/; // KeyboardEvent.code values: "KeyM", "Space", "F13"
  const isIndex = (value, max) => Number.isInteger(value) && value >= 0 && value <= max;
  const isSign = (value) => value === 1 || value === -1;

  function bindingProblem(binding) {
    if (!binding || typeof binding !== "object") return "not an input";
    const fields = Object.keys(binding).sort().join(",");
    if (fields === "key" && typeof binding.key === "string" && KEY_CODE.test(binding.key)) return null;
    if (fields === "button" && isIndex(binding.button, MAX_BUTTON)) return null;
    if (fields === "axis,sign" && isIndex(binding.axis, MAX_AXIS) && isSign(binding.sign)) return null;
    return `a key, a button from 0 to ${MAX_BUTTON}, or an axis from 0 to ${MAX_AXIS} with a sign`;
  }

  // What is wrong with a mapping (saved, or typed on the joystick page), in words; none if
  // it can be used.
  function mappingProblems(mapping) {
    if (!mapping || typeof mapping !== "object") return ["not a mapping"];
    const problems = [];
    for (const axis of STICK) {
      const chosen = mapping.axes ? mapping.axes[axis] : undefined;
      if (chosen === null) continue;
      const [index, sign] = Array.isArray(chosen) ? chosen : [];
      if (!isIndex(index, MAX_AXIS)) problems.push(`${axis} axis: empty, or a number from 0 to ${MAX_AXIS}`);
      if (!isSign(sign)) problems.push(`${axis} axis: a sign of 1 or -1`);
    }
    for (const button of BUTTONS) {
      const chosen = mapping.buttons ? mapping.buttons[button] : undefined;
      if (chosen !== null && !isIndex(chosen, MAX_BUTTON)) {
        problems.push(`${button} button: empty, or a number from 0 to ${MAX_BUTTON}`);
      }
    }
    const twist = mapping.twistButtons;
    if (twist !== null && !(Array.isArray(twist) && twist.length === 2 && twist.every((b) => isIndex(b, MAX_BUTTON)))) {
      problems.push(`twist buttons: both empty, or both numbers from 0 to ${MAX_BUTTON}`);
    }
    const deadZone = mapping.deadZone;
    if (typeof deadZone !== "number" || !(deadZone >= 0 && deadZone <= MAX_DEAD_ZONE)) {
      problems.push(`dead zone: a number from 0 to ${MAX_DEAD_ZONE}`);
    }
    if (mapping.inputs !== undefined) problems.push(...inputsProblems(mapping.inputs));
    return problems;
  }

  function inputsProblems(inputs) {
    if (!inputs || typeof inputs !== "object") return ["inputs: one list per control"];
    const problems = [];
    const unknown = Object.keys(inputs).filter((name) => !CONTROLS.includes(name));
    if (unknown.length) problems.push(`inputs: only ${CONTROLS.join(", ")}`);
    for (const name of CONTROLS) {
      const list = inputs[name];
      if (!Array.isArray(list) || list.length > MAX_BINDINGS) {
        problems.push(`${name}: a list of at most ${MAX_BINDINGS} inputs`);
        continue;
      }
      const problem = list.map(bindingProblem).find(Boolean);
      if (problem) problems.push(`${name}: ${problem}`);
    }
    return problems;
  }

  const inputsOf = (mapping) => mapping.inputs || DEFAULT_INPUTS;

  // The controls nothing drives in a mapping: a stick direction with neither an axis nor
  // an input, a button with neither a gamepad button nor an input.
  function unboundControls(mapping) {
    const inputs = inputsOf(mapping);
    const twist = (sign) => Boolean(mapping.twistButtons) || inputs[`twist${sign}`].length > 0;
    const bound = {
      "x+": mapping.axes.x || inputs["x+"].length, "x-": mapping.axes.x || inputs["x-"].length,
      "y+": mapping.axes.y || inputs["y+"].length, "y-": mapping.axes.y || inputs["y-"].length,
      "twist+": mapping.axes.twist || twist("+"), "twist-": mapping.axes.twist || twist("-"),
    };
    for (const button of BUTTONS) bound[button] = mapping.buttons[button] !== null || inputs[button].length > 0;
    return CONTROLS.filter((name) => !bound[name]);
  }

  // A binding in words, for people: "key M", "gamepad button 3", "gamepad axis 4 +".
  function describeBinding(binding) {
    if (binding.key !== undefined) return `key ${binding.key.replace(/^(Key|Digit)/, "")}`;
    if (binding.button !== undefined) return `gamepad button ${binding.button}`;
    return `gamepad axis ${binding.axis} ${binding.sign > 0 ? "+" : "−"}`;
  }

  function loadMapping() {
    try {
      const saved = JSON.parse(localStorage.getItem(STORAGE_KEY));
      if (saved === null) return null;
      const problems = mappingProblems(saved);
      if (problems.length === 0) return saved;
      console.warn("ignoring a saved joystick mapping that cannot be used:", problems.join("; "));
    } catch (error) {
      console.warn("ignoring a saved joystick mapping that does not parse", error);
    }
    return null;
  }

  function presetName(pad) {
    return pad && pad.mapping === "standard" ? "standard" : "flight-stick";
  }

  const CONTROL_ELEMENTS = "button, input, select, textarea, a[href], summary, [contenteditable]";
  const onControl = (target) => Boolean(target && target.closest && target.closest(CONTROL_ELEMENTS));

  function firstGamepad() {
    const pads = navigator.getGamepads ? Array.from(navigator.getGamepads()).filter(Boolean) : [];
    return pads[0] || null;
  }

  class Input {
    // onSample(sample, source) is called at every poll. A press is in one sample only:
    // one made while the page cannot send (no connection) is dropped, not acted on later.
    // options.mapping: the mapping to use instead of the one saved in this browser (a
    // study participant's, from the server); options.claimKeys: keys bound to a control
    // do only that (a bound Space does not also press the focused button).
    constructor(onSample, options = {}) {
      this.onSample = onSample;
      this.mapping = options.mapping || loadMapping();
      this.claimKeys = Boolean(options.claimKeys);
      this.keysDown = new Set();
      this.latched = new Set(); // button names pressed since the last sample handed over
      this.sent = new Set(); // the buttons of the last sample handed over
      this.padButtonsDown = new Set();
      this.gamepadName = null;
      this.listenTo(window);
      const tick = () => {
        this.poll();
        requestAnimationFrame(tick);
      };
      requestAnimationFrame(tick);
      this.timer = setInterval(() => this.poll(), POLL_MS);
    }

    // Key events from the page and from same-origin frames (the 3D view). With claimKeys,
    // a key pressed on a focused control (a button, a field) is that control's: Space or
    // Enter bound to the gripper still presses a focused Continue; any other key bound to
    // a control is only that control's: heard first (in the capture phase) and stopped, so
    // the 3D view's own camera keys (W A S D Q E, the arrows) never act on a key the
    // participant's mapping binds.
    listenTo(target) {
      const onKeyDown = (event) => {
        if (this.claimKeys && onControl(event.target)) return;
        const controls = this.controlsOfKey(event.code);
        if (controls.length === 0) return;
        this.keysDown.add(event.code);
        if (this.claimKeys) {
          event.preventDefault();
          event.stopPropagation();
        }
        if (event.repeat) return;
        for (const name of controls) if (BUTTONS.includes(name) && !this.heldElsewhere(name, event.code)) this.latched.add(name);
      };
      target.addEventListener("keydown", onKeyDown, { capture: true });
      target.addEventListener("keyup", (event) => this.keysDown.delete(event.code));
      target.addEventListener("blur", () => this.keysDown.clear());
    }

    // Whether a button is held down by something other than the key ``code`` (another
    // key, or the gamepad at the last poll): that key's press is then no new press.
    heldElsewhere(name, code) {
      const inputs = inputsOf(this.mappingFor(firstGamepad()));
      const byKey = inputs[name].some((b) => b.key !== undefined && b.key !== code && this.keysDown.has(b.key));
      return byKey || this.padButtonsDown.has(name);
    }

    controlsOfKey(code) {
      const inputs = inputsOf(this.mappingFor(firstGamepad()));
      return CONTROLS.filter((name) => inputs[name].some((binding) => binding.key === code));
    }

    // The mapping in use: the given or saved one, else the preset for the gamepad seen.
    mappingFor(pad) {
      return this.mapping || PRESETS[presetName(pad)];
    }

    saveMapping(mapping) {
      this.mapping = mapping;
      localStorage.setItem(STORAGE_KEY, JSON.stringify(mapping));
    }

    forgetMapping() {
      this.mapping = null;
      localStorage.removeItem(STORAGE_KEY);
    }

    // How far a binding is held, 0 .. 1: a key or button 0 or 1, an axis as far as it
    // goes the binding's way (after the dead zone).
    level(binding, pad, deadZone) {
      if (binding.key !== undefined) return this.keysDown.has(binding.key) ? 1 : 0;
      if (!pad) return 0;
      if (binding.button !== undefined) return pad.buttons[binding.button]?.pressed ? 1 : 0;
      return Math.max(0, applyDeadZone(binding.sign * (pad.axes[binding.axis] ?? 0), deadZone));
    }

    sample(pad) {
      const mapping = this.mappingFor(pad);
      const inputs = inputsOf(mapping);
      const held = (name) => Math.max(0, ...inputs[name].map((b) => this.level(b, pad, mapping.deadZone)));
      const padButton = (index) => Boolean(pad && index !== null && pad.buttons[index]?.pressed);
      const padAxis = (chosen) =>
        pad && chosen ? applyDeadZone(chosen[1] * (pad.axes[chosen[0]] ?? 0), mapping.deadZone) : 0;
      const axes = STICK.map((axis) => padAxis(mapping.axes[axis]) + held(`${axis}+`) - held(`${axis}-`));
      if (mapping.twistButtons) {
        const [ccw, cw] = mapping.twistButtons;
        axes[2] += (padButton(ccw) ? 1 : 0) - (padButton(cw) ? 1 : 0);
      }
      const down = (name) =>
        padButton(mapping.buttons[name]) ||
        inputs[name].some((b) => b.key === undefined && this.level(b, pad, mapping.deadZone) > AXIS_PRESS);
      const padDown = BUTTONS.filter(down);
      for (const name of padDown) if (!this.padButtonsDown.has(name)) this.latched.add(name);
      this.padButtonsDown = new Set(padDown);
      const keyDown = BUTTONS.filter((name) => inputs[name].some((b) => b.key !== undefined && this.keysDown.has(b.key)));
      return { axes: axes.map(clamp), buttons: [...new Set([...padDown, ...keyDown])] };
    }

    poll() {
      const now = performance.now();
      if (this.lastPoll !== undefined && now - this.lastPoll < POLL_MS / 2) return;
      this.lastPoll = now;
      const pad = firstGamepad();
      this.gamepadName = pad ? pad.id : null;
      const sample = this.sample(pad);
      const source = pad ? "gamepad" : "keyboard";
      const buttons = [...new Set([...sample.buttons, ...this.latched])];
      // Held at the last sample and pressed again since: released first.
      const again = buttons.filter((name) => this.latched.has(name) && this.sent.has(name));
      if (again.length) this.onSample({ axes: sample.axes, buttons: buttons.filter((b) => !again.includes(b)) }, source);
      this.latched.clear();
      this.sent = new Set(buttons);
      this.onSample({ axes: sample.axes, buttons }, source);
    }
  }

  return {
    Input,
    PRESETS,
    CONTROLS,
    DEFAULT_INPUTS,
    AXIS_PRESS,
    applyDeadZone,
    presetName,
    firstGamepad,
    mappingProblems,
    describeBinding,
    unboundControls,
  };
})();
