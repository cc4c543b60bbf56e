// The domain page: restore a version (after a confirmation), then show the grown timeline;
// set or move an alias (after a confirmation when it moves).
"use strict";

document.addEventListener("DOMContentLoaded", () => {
  const state = document.getElementById("restore-state");
  document.querySelectorAll("button.restore").forEach((button) => {
    button.addEventListener("click", async () => {
      const { domain, version } = button.dataset;
      if (!window.confirm(`Make version ${version} of ${domain} the head again? This adds a new version equal to v${version}; nothing is deleted.`)) return;
      button.disabled = true;
      state.textContent = `restoring v${version}…`;
      const r = await MS.api("POST", `/domains/${encodeURIComponent(domain)}/restore`, { version: Number(version) });
      if (r.ok) {
        state.textContent = r.data.created ? `v${r.data.head} is the head now (equal to v${version})` : `v${version} is the head already`;
        window.location.assign(`/ui/domains/${encodeURIComponent(domain)}?restored=${r.data.head}`);
        return;
      }
      MS.needToken(r);
      state.textContent = "restore failed: " + (typeof r.data === "object" ? JSON.stringify(r.data.detail) : r.data);
      button.disabled = false;
    });
  });
  const form = document.getElementById("alias-form");
  if (form) {
    form.addEventListener("submit", async (event) => {
      event.preventDefault();
      const alias = form.elements.alias.value.trim();
      const version = Number(form.elements.version.value);
      const note = form.elements.note.value;
      const known = [...document.querySelectorAll("table.aliases td.mono")].map((td) => td.textContent);
      if (known.includes(alias) && !window.confirm(`Move alias ${alias} to version ${version}? Robots that pull it get v${version}.`)) return;
      const status = document.getElementById("alias-state");
      const r = await MS.api("PUT", `/domains/${encodeURIComponent(form.dataset.domain)}/aliases/${encodeURIComponent(alias)}`, { version, note });
      if (r.ok) {
        window.location.assign(`/ui/domains/${encodeURIComponent(form.dataset.domain)}#aliases`);
        return;
      }
      MS.needToken(r);
      status.textContent = "not set: " + (typeof r.data === "object" ? JSON.stringify(r.data.detail) : r.data);
    });
  }
});
