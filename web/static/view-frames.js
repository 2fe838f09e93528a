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

  return { WATCHING, hideNotices, capFrames, eachView, watchOnly };
})();
