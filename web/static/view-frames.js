// The 3D view's frame (viser's client in an iframe of the same origin), made lighter for
// the page around it: its own notices hidden, its animation frames capped. Used by the
// participant's live page (web/static/live.js) and the experimenter's spectate and
// replay pages (web/static/admin-live.js, admin-replay.js).
//
// Why the cap: in a browser that draws WebGL in software, each frame of the view is one
// long task on the thread that also runs the page's own script, and the page's input,
// polls and clicks then come seconds late. viser has no frame-rate option of its own.
"use strict";

window.PointAndGoViewFrames = (() => {
  // viser's own notices (e.g. "Software WebGL rendering detected") sit over the view.
  const NOTICES = ".mantine-Notifications-root { display: none !important; }";

  // What a page that only watches the view caps it at: the participant's page's first
  // step down (web/static/live.js VIEW_STEPS), which leaves the page at least half of
  // its thread however slowly the view draws.
  const WATCHING = { maxFps: 20, idleRatio: 1 };

  function hideNotices(frame) {
    const style = frame.document.createElement("style");
    style.textContent = NOTICES;
    frame.document.head.append(style);
  }

  // Cap the view's animation frames: frames come at most maxFps a second, and after each
  // the page gets idle time of at least idleRatio times the frame's own length (its
  // script and its drawing), however slow frames get.
  function capFrames(frame, cap) {
    if (frame.pointandgoFrameCap) {
      Object.assign(frame.pointandgoFrameCap, cap); // already capped: a new cap
      return;
    }
    frame.pointandgoFrameCap = { ...cap };
    const requestFrame = frame.requestAnimationFrame.bind(frame);
    let start = -Infinity;
    let length = 0;
    frame.requestAnimationFrame = (callback) => {
      const { maxFps, idleRatio } = frame.pointandgoFrameCap;
      const due = Math.max(start + 1000 / maxFps, start + length * (1 + idleRatio));
      return frame.setTimeout(
        () =>
          requestFrame((time) => {
            const began = performance.now();
            start = began; // the next frame's due time counts from here
            callback(time);
            // A timer runs after the frame's rendering update, so this counts the wait
            // for the drawing too (in software compositing, a read-back of the canvas).
            frame.setTimeout(() => (length = performance.now() - began), 0);
          }),
        Math.max(0, due - performance.now()),
      );
    };
  }

  // Call shown() once the view shows the scene and keeps up: its largest canvas (viser's
  // WebGL one: viser mounts an empty 2D canvas before it) has drawn FAST_FRAMES frames in
  // a row, each within FAST_MS of the one before (while the scene's meshes come and its
  // shaders compile, a view drawn in software stalls for seconds), and then holds a
  // picture of more than one colour (the scene, not only its background). Reading the
  // picture back costs a few hundred milliseconds in software, so it is looked at only
  // then, LOOK_MS apart at most. A view that never keeps up is shown SHOWN_AFTER_MS after
  // its canvas came, as it is. It looks at the view's animation frames: a hidden page runs
  // none (nobody sees it). The participant's page reports it, and a study trial's clock
  // starts then (server/live/loop.py).
  const FAST_MS = 250;
  const FAST_FRAMES = 5;
  const LOOK_MS = 500;
  const SHOWN_AFTER_MS = 10000;
  const PROBE = { width: 32, height: 24 }; // the picture, scaled down to this
  const ONE_COLOUR = 8; // grey levels (0-255) between its darkest and lightest pixel

  function whenDrawn(frame, shown) {
    const probe = Object.assign(document.createElement("canvas"), PROBE);
    const context = probe.getContext("2d", { willReadFrequently: true });
    let canvasSince = null;
    let lastFrame = null;
    let fast = 0;
    let lastLook = -Infinity;
    const look = (now) => {
      if (frame.closed) return;
      const canvas = largestCanvas(frame);
      if (!canvas) {
        canvasSince = lastFrame = null;
        fast = 0;
      } else {
        canvasSince ??= now;
        fast = lastFrame !== null && now - lastFrame < FAST_MS ? fast + 1 : 0;
        lastFrame = now;
        if (now - canvasSince >= SHOWN_AFTER_MS) {
          shown();
          return;
        }
        if (fast >= FAST_FRAMES && now - lastLook >= LOOK_MS) {
          const picture = greyPicture(canvas, context);
          lastLook = lastFrame = performance.now(); // the read-back's own time is no frame's
          if (Math.max(...picture) - Math.min(...picture) > ONE_COLOUR) {
            shown();
            return;
          }
        }
      }
      frame.requestAnimationFrame(look);
    };
    frame.requestAnimationFrame(look);
  }

  function largestCanvas(frame) {
    let largest = null;
    for (const canvas of frame.document.querySelectorAll("canvas")) {
      if (canvas.width * canvas.height > (largest ? largest.width * largest.height : 0)) largest = canvas;
    }
    return largest;
  }

  // The canvas as PROBE's grey levels.
  function greyPicture(canvas, context) {
    context.clearRect(0, 0, PROBE.width, PROBE.height);
    context.drawImage(canvas, 0, 0, PROBE.width, PROBE.height);
    const rgba = context.getImageData(0, 0, PROBE.width, PROBE.height).data;
    const grey = new Float32Array(PROBE.width * PROBE.height);
    for (let i = 0; i < grey.length; i += 1) {
      grey[i] = 0.299 * rgba[4 * i] + 0.587 * rgba[4 * i + 1] + 0.114 * rgba[4 * i + 2];
    }
    return grey;
  }

  // Call hook(frame) once for each page the iframe loads (each reload too; about:blank
  // is no page), the one already loaded before this ran included.
  function eachView(iframe, hook) {
    const loaded = () => {
      const frame = iframe.contentWindow;
      if (!frame || frame.location.href === "about:blank" || frame.document.pointandgoHooked) return;
      frame.document.pointandgoHooked = true;
      hook(frame);
    };
    iframe.addEventListener("load", loaded);
    // The view may have loaded before this ran: then no load event comes.
    if (iframe.contentDocument && iframe.contentDocument.readyState === "complete") loaded();
  }

  // A view that is only watched (the experimenter's): no notices, frames capped.
  function watchOnly(iframe) {
    eachView(iframe, (frame) => {
      hideNotices(frame);
      capFrames(frame, WATCHING);
    });
  }

  return { WATCHING, hideNotices, capFrames, whenDrawn, eachView, watchOnly };
})();
