// The admin pages' small helpers, no build step: a button with data-copy="ID" copies
// the value of the field ID to the clipboard and says so in the element with
// data-copied-for="ID" (a live region). Without the clipboard API (an http page
// that is not localhost), the field is selected for the experimenter to copy.
"use strict";

for (const button of document.querySelectorAll("[data-copy]")) {
  button.addEventListener("click", async () => {
    const id = button.dataset.copy;
    const field = document.getElementById(id);
    const said = document.querySelector(`[data-copied-for="${id}"]`);
    if (!field) return;
    try {
      await navigator.clipboard.writeText(field.value);
      if (said) said.textContent = "Copied.";
    } catch {
      field.focus();
      field.select();
      if (said) said.textContent = "Selected: press Ctrl+C (or ⌘C) to copy.";
    }
  });
}
