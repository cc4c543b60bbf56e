// The scene page: while a worker renders the picture, ask again every two seconds; then show it.
"use strict";

(() => {
  const box = document.getElementById("scene-picture");
  // an object's row and its name on the picture light up together
  document.querySelectorAll("tr[data-object]").forEach((row) => {
    const name = row.dataset.object;
    const on = (yes) => box.querySelectorAll(`.label[data-name="${CSS.escape(name)}"]`)
      .forEach((l) => l.classList.toggle("hi", yes));
    row.addEventListener("mouseenter", () => on(true));
    row.addEventListener("mouseleave", () => on(false));
  });
  if (!box || box.dataset.state !== "rendering") return;
  const started = Date.now();
  async function poll() {
    const r = await fetch(`/ui/scenes/${encodeURIComponent(box.dataset.scene)}/picture`,
      { headers: MS.authHeaders("GET"), cache: "no-store" });
    if (r.status === 200) {
      box.innerHTML = await r.text();
      box.dataset.state = "ready";
      MS.whenPicturesLoad(box);
      return;
    }
    const waited = (Date.now() - started) / 1000;
    const note = document.getElementById("rendering");
    if (note && waited > 30) {
      note.textContent = `still rendering after ${waited.toFixed(0)} s: is a worker running (metaskill worker, or metaskill serve with workers)?`;
    }
    setTimeout(poll, 2000);
  }
  setTimeout(poll, 1000);
})();
