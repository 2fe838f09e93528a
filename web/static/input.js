// Joystick input for a live session: the Gamepad API, polled on every animation
// frame and at least at 60 Hz by a timer (animation frames stall when the page is
// hidden or the 3D view is slow), with a keyboard fallback.
//
// A sample is {axes: [x, y, twist], buttons: [...]}, each axis in [-1, 1] after the
// dead zone: x tilt right +, y tilt forward (away from the user) +, twist
// counter-clockwise seen from above +. Buttons: "mode", "open", "close".
//
// Presses are latched, as the server's input latch does: a button pressed since the
// last sample was handed over is in the next sample even if it is already released,
// so a key that went down and up between two samples (a starved page samples
// rarely) still counts, once. The Gamepad API has no events, so a gamepad button is
// seen only if it is down at a poll.
"use strict";

const PointAndGoInput = (() => {
  const STORAGE_KEY = "pointandgo.mapping";
  const POLL_MS = 16; // the timer's floor: 60 Hz

  // Presets (named on the joystick check page). axes: [index, sign] per stick axis; the
  // browser's y axis is + toward the user. twistButtons: [counter-clockwise, clockwise]
  // button indices that twist at full rate as well as the twist axis, or null.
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

  // Keys that do not clash with the viewer's camera (W A S D Q E and the arrows).
  const KEYS = {
    KeyI: ["y", 1], KeyK: ["y", -1], KeyL: ["x", 1], KeyJ: ["x", -1], KeyU: ["twist", 1], KeyO: ["twist", -1],
  };
  const KEY_BUTTONS = { KeyM: "mode", KeyC: "close", KeyV: "open" };

  // The Gamepad API reports axes in [-1, 1]; a little past that is a device's rounding,
  // far past it (or NaN) a broken reading, which must not move the arm.
  const AXIS_MAX_READING = 1.05;

  function applyDeadZone(value, deadZone) {
    const magnitude = Math.abs(value);
    if (!Number.isFinite(value) || magnitude <= deadZone || magnitude > AXIS_MAX_READING) return 0;
    return Math.sign(value) * Math.min(1, (magnitude - deadZone) / (1 - deadZone));
  }

  const clamp = (value) => Math.max(-1, Math.min(1, value));

  const MAX_AXIS = 15;
  const MAX_BUTTON = 31;
  const MAX_DEAD_ZONE = 0.9;
  const isIndex = (value, max) => Number.isInteger(value) && value >= 0 && value <= max;

  // What is wrong with a mapping (saved, or typed on the joystick page), in words; none if
  // it can be used.
  function mappingProblems(mapping) {
    if (!mapping || typeof mapping !== "object") return ["not a mapping"];
    const problems = [];
    for (const axis of ["x", "y", "twist"]) {
      const [index, sign] = (mapping.axes && mapping.axes[axis]) || [];
      if (!isIndex(index, MAX_AXIS)) problems.push(`${axis} axis: a number from 0 to ${MAX_AXIS}`);
      if (sign !== 1 && sign !== -1) problems.push(`${axis} axis: a sign of 1 or -1`);
    }
    for (const button of ["mode", "open", "close"]) {
      if (!isIndex(mapping.buttons && mapping.buttons[button], MAX_BUTTON)) {
        problems.push(`${button} button: a number from 0 to ${MAX_BUTTON}`);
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
    return problems;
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

  function firstGamepad() {
    const pads = navigator.getGamepads ? Array.from(navigator.getGamepads()).filter(Boolean) : [];
    return pads[0] || null;
  }

  class Input {
    // onSample(sample, source) is called at every poll. A press is in one sample only:
    // one made while the page cannot send (no connection) is dropped, not acted on later.
    constructor(onSample) {
      this.onSample = onSample;
      this.mapping = loadMapping();
      this.keysDown = new Set();
      this.latched = new Set(); // button names pressed since the last sample handed over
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

    // Key events from the page and from same-origin frames (the 3D view).
    listenTo(target) {
      target.addEventListener("keydown", (event) => {
        if (event.code in KEYS || event.code in KEY_BUTTONS) this.keysDown.add(event.code);
        if (event.code in KEY_BUTTONS && !event.repeat) this.latched.add(KEY_BUTTONS[event.code]);
      });
      target.addEventListener("keyup", (event) => this.keysDown.delete(event.code));
      target.addEventListener("blur", () => this.keysDown.clear());
    }

    // The mapping in use: the saved one, else the preset for the gamepad seen.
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

    gamepadSample() {
      const pad = firstGamepad();
      if (!pad) {
        this.gamepadName = null;
        return null;
      }
      this.gamepadName = pad.id;
      const mapping = this.mappingFor(pad);
      const axis = ([index, sign]) => applyDeadZone(sign * (pad.axes[index] ?? 0), mapping.deadZone);
      const pressed = (index) => Boolean(pad.buttons[index] && pad.buttons[index].pressed);
      const buttons = Object.entries(mapping.buttons)
        .filter(([, index]) => pressed(index))
        .map(([name]) => name);
      for (const name of buttons) if (!this.padButtonsDown.has(name)) this.latched.add(name);
      this.padButtonsDown = new Set(buttons);
      let twist = axis(mapping.axes.twist);
      if (mapping.twistButtons) {
        const [ccw, cw] = mapping.twistButtons;
        twist = clamp(twist + (pressed(ccw) ? 1 : 0) - (pressed(cw) ? 1 : 0));
      }
      return { axes: [axis(mapping.axes.x), axis(mapping.axes.y), twist], buttons };
    }

    keyboardSample() {
      const axes = { x: 0, y: 0, twist: 0 };
      for (const code of this.keysDown) {
        if (code in KEYS) axes[KEYS[code][0]] += KEYS[code][1];
      }
      const buttons = [...this.keysDown].filter((code) => code in KEY_BUTTONS).map((code) => KEY_BUTTONS[code]);
      return { axes: [clamp(axes.x), clamp(axes.y), clamp(axes.twist)], buttons };
    }

    poll() {
      const now = performance.now();
      if (this.lastPoll !== undefined && now - this.lastPoll < POLL_MS / 2) return;
      this.lastPoll = now;
      const keyboard = this.keyboardSample();
      const pad = this.gamepadSample();
      // Keys in use win over a gamepad at rest; otherwise the gamepad.
      const keysActive = keyboard.buttons.length > 0 || keyboard.axes.some((v) => v !== 0);
      const sample = pad && !keysActive ? pad : keyboard;
      const buttons = [...new Set([...sample.buttons, ...this.latched])];
      this.latched.clear();
      this.onSample({ axes: sample.axes, buttons }, pad ? "gamepad" : "keyboard");
    }
  }

  return { Input, PRESETS, applyDeadZone, presetName, firstGamepad, mappingProblems };
})();
