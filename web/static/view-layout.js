// The live page's two views (web/templates/live_view.html): the participant's seat
// (#view) and above the table (#view-above, whose camera the server sets:
// server/live/cameras.py). The participant may swap them, enlarge the small one, and put
// the seat's view back where it started; the layout is reported with the page's client
// report (web/static/live.js), and a study trial's log keeps it (a "view" event).
//
// The view from above is drawn at a capped frame rate (it is small, and the page's own
// script must keep the stick's rate: web/static/view-frames.js).
"use strict";

window.PointAndGoViewLayout = (() => {
  const views = document.querySelector(".views");
  if (!views) return null;
  const seat = document.getElementById("view");
  const above = document.getElementById("view-above");
  const swap = document.getElementById("view-swap");
  const enlarge = document.getElementById("view-enlarge");
  const reset = document.getElementById("view-reset");
  // The view from above changes only as the arm moves: 10 frames a second show that,
  // at a small share of what the seat's view costs.
  const ABOVE_FRAMES = { maxFps: 10, idleRatio: 1 };
  // viser's own "Reset View" (in its panel, which the page never shows: the view's page
  // hides it, server/webapp/routes/viewer.py) turns the client's camera back to its
  // start: the seat.
  const VISER_RESET = "Reset View";

  let swapped = false;
  let enlarged = false;

  function layout() {
    if (swapped) return "swapped";
    return enlarged ? "enlarged" : "inset";
  }

  function show() {
    views.dataset.layout = layout();
    seat.classList.toggle("large", !swapped);
    seat.classList.toggle("small", swapped);
    above.classList.toggle("large", swapped);
    above.classList.toggle("small", !swapped);
    swap.setAttribute("aria-pressed", String(swapped));
    enlarge.setAttribute("aria-pressed", String(enlarged));
    enlarge.disabled = swapped;
  }

  function resetSeat() {
    const frame = seat.contentWindow;
    const button = frame && [...frame.document.querySelectorAll("button")].find((b) => b.textContent.trim() === VISER_RESET);
    if (button) button.click();
    return Boolean(button);
  }

  swap.addEventListener("click", () => {
    swapped = !swapped;
    show();
  });
  enlarge.addEventListener("click", () => {
    enlarged = !enlarged;
    show();
  });
  reset.addEventListener("click", resetSeat);
  PointAndGoViewFrames.eachView(above, (frame) => {
    PointAndGoViewFrames.hideNotices(frame);
    PointAndGoViewFrames.capFrames(frame, ABOVE_FRAMES);
  });
  show();
  return { layout, resetSeat };
})();
