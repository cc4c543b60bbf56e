// The scene upload page: the chosen bundle goes to POST /scenes as it is (zip or tar.gz);
// the API's reason for refusing it is shown, a new scene's page is opened.
"use strict";

(() => {
  const form = document.getElementById("upload-form");
  if (!form) return;
  const state = document.getElementById("upload-state");
  const error = document.getElementById("upload-error");
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    const file = document.getElementById("bundle-file").files[0];
    if (!file) return;
    error.textContent = "";
    state.textContent = "uploading " + file.name + "…";
    const zip = file.name.toLowerCase().endsWith(".zip");
    const headers = { "Content-Type": zip ? "application/zip" : "application/gzip", Accept: "application/json", ...MS.authHeaders("POST") };
    const r = await fetch("/scenes", { method: "POST", headers, body: file, credentials: "same-origin" });
    let data = null;
    try { data = await r.json(); } catch (e) { data = null; }
    if (r.status === 201 && data) {
      state.textContent = "scene " + data.scene.name + " added";
      window.location.assign("/ui/scenes/" + encodeURIComponent(data.scene.name) + "?uploaded=1");
      return;
    }
    state.textContent = "";
    const detail = data && data.detail ? (typeof data.detail === "string" ? data.detail : JSON.stringify(data.detail)) : "the service answered " + r.status;
    error.textContent = "refused (" + r.status + "): " + detail;
    MS.needToken({ status: r.status, data });
  });
})();
