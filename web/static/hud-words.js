// The live page's HUD in words (web/static/live.js): what each of its rows says of a
// state message from the input socket (server/webapp/routes/input_socket.py: HUD_FIELDS).
"use strict";

window.PointAndGoHudWords = (() => {
  // Measured closure (0 open .. 1 closed): fingers closed on nothing reach about 1.0;
  // stopped short of GRIPPER_SHUT, they are closed on something.
  const GRIPPER_SHUT = 0.9;
  const GRIPPER_MOVING = 0.01; // closure change between two HUD messages (0.1 s) that is motion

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

  // A timeout ends at the limit (the last state seen may be a tenth of a second short of
  // it: "0:07 of 0:08"); a success about when it is said; else the time is not known.
  function endedTime(last, outcome) {
    const limit = last.time_limit_s;
    if (outcome === "timeout" && typeof limit === "number") return `time is up: ${clock(limit)} of ${clock(limit)}`;
    if (outcome === "success") return `done at ${clock(typeof limit === "number" ? Math.min(last.t, limit) : last.t)}`;
    return "the run has ended";
  }

  // A study trial waits, its clock at 0, until the page's 3D view has drawn (server/live/loop.py).
  const WAITING_FOR_VIEW = "waiting: the trial starts when the 3D view is shown";

  // After a mode switch the new mode ignores the stick until it has been let go once
  // (controllers/stick_after_switch.py): the HUD's waits_for_neutral.
  const WAITING_FOR_NEUTRAL = "waiting: let go of the stick to move in the new mode";

  // The arm cannot move as asked: it presses on something (the HUD's held_back_by, in
  // words: scenes/body_words.py), which a participant far away cannot feel.
  const heldBackWords = (what) => `held back: pressing on ${what}`;

  return {
    WAITING_FOR_VIEW,
    WAITING_FOR_NEUTRAL,
    heldBackWords,
    clock,
    timeWords,
    endedTime,
    gripperWords,
    progressWords,
  };
})();
