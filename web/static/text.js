// Text written into the page only where it changes (the live page's HUD, the spectate
// page's, the joystick page's readings): each write, even of the text an element has,
// has the browser lay out and paint the page again, and the live page's input source,
// written at its every sample, kept a core busy compositing 60 frames a second in a
// browser that draws without a GPU (the 3D view left out).
"use strict";

window.PointAndGoText = {
  // ``text`` into ``element`` as textContent takes it (null and undefined: empty).
  write(element, text) {
    const shown = String(text ?? "");
    if (element.textContent !== shown) element.textContent = shown;
  },
};
