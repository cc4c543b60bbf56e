// The job page, live: the job's event stream fills the log and the counters; at `end` the
// outcome section is fetched again, rendered by the server.
"use strict";

(() => {
  const MAX_ROWS = 400; // older iteration rows are dropped beyond this
  const root = document.getElementById("job");
  if (!root) return;
  const jobId = root.dataset.jobId;
  const budget = Number(root.dataset.budget) || 0;
  const started = root.dataset.started ? Date.parse(root.dataset.started) : null;
  const finishedAt = root.dataset.finished ? Date.parse(root.dataset.finished) : null;
  const $ = (id) => document.getElementById(id);
  const tbody = document.querySelector("#events tbody");
  let count = 0;
  let ended = Boolean(finishedAt);
  let startMs = started;
  let ticker = null;

  function badge(cls, text) {
    return MS.el("span", { class: "badge " + cls, text });
  }

  function setStatus(status) {
    root.dataset.status = status;
    $("job-status").replaceChildren(badge("st-" + status, status));
  }

  function setOutcome(outcome) {
    if (outcome) $("job-outcome").replaceChildren(badge("oc-" + outcome, outcome.replace(/_/g, " ")));
  }

  function showElapsed(seconds) {
    $("elapsed").textContent = seconds.toFixed(0) + " s";
    if (budget > 0) $("bar").style.width = Math.min(100, (100 * seconds) / budget).toFixed(1) + "%";
  }

  function tick() {
    if (startMs === null) return;
    const end = ended && finishedAt ? finishedAt : Date.now();
    showElapsed(Math.max(0, (end - startMs) / 1000));
  }

  const SKIP = new Set(["type", "event", "t", "time"]);
  function brief(value) {
    if (value === null || value === undefined) return "";
    if (typeof value === "object") return JSON.stringify(value);
    return String(value);
  }

  // What an event says, in a line.
  function summary(type, ev) {
    switch (type) {
      case "status": return ev.status + (ev.pid ? " (worker pid " + ev.pid + ")" : "");
      case "phase": return ev.phase + (ev.scene ? " " + ev.scene : "") + (ev.head ? " on v" + ev.head : "");
      case "phase_started": return ev.phase + (ev.budget_s !== undefined ? ", " + Number(ev.budget_s).toFixed(1) + " s" : "");
      case "iteration": return (ev.phase || "") + " #" + (ev.n ?? "?") + (ev.length !== undefined ? ", length " + ev.length : "");
      case "verification": return (ev.ok ? "✔ " : "✘ ") + (ev.goal || "") + (ev.variant ? " [" + ev.variant + "]" : "") + " — " + (ev.how || "") + (ev.message ? ": " + ev.message : "");
      case "result": return (ev.outcome || "") + (ev.message ? ": " + ev.message : "") + (ev.version ? " (v" + ev.version + ")" : "");
      case "end": return (ev.status || "") + (ev.error ? ": " + ev.error : "");
      default: {
        const parts = [];
        for (const [k, v] of Object.entries(ev)) if (!SKIP.has(k)) parts.push(k + "=" + brief(v));
        const text = parts.join(" ");
        return text.length > 240 ? text.slice(0, 237) + "…" : text;
      }
    }
  }

  function addRow(id, type, ev) {
    const cls = "ev-" + type + (type === "verification" && !ev.ok ? " bad" : "");
    tbody.append(MS.el("tr", { class: cls },
      MS.el("td", { text: id === null ? "" : String(id) }),
      MS.el("td", { text: typeof ev.t === "number" ? ev.t.toFixed(1) : "" }),
      MS.el("td", { text: type }),
      MS.el("td", { class: "mono", text: summary(type, ev) })));
    if (tbody.rows.length > MAX_ROWS) {
      const old = Array.from(tbody.rows).find((r) => r.classList.contains("ev-iteration"));
      (old || tbody.rows[0]).remove();
    }
  }

  async function refreshOutcome() {
    const r = await fetch(`/ui/jobs/${jobId}/outcome`, { headers: MS.authHeaders("GET"), cache: "no-store" });
    if (r.ok) {
      $("outcome").innerHTML = await r.text();
      MS.whenPicturesLoad($("outcome"));
    }
  }

  function onEvent(id, type, ev) {
    count += 1;
    $("event-count").textContent = String(count);
    addRow(id, type, ev);
    if (type === "status" && ev.status === "running") {
      setStatus("running");
      if (startMs === null) startMs = Date.now();
      if (!ticker && !ended) ticker = setInterval(tick, 1000);
    } else if (type === "phase" || type === "phase_started") {
      $("phase").textContent = ev.phase;
    } else if (type === "iteration" || type === "goal_reached" || type === "mcts") {
      if (ev.n !== undefined) $("iterations").textContent = String(ev.n);
      if (ev.phase) $("phase").textContent = ev.phase;
    } else if (type === "phase_finished" && ev.iterations !== undefined) {
      $("iterations").textContent = String(ev.iterations);
    } else if (type === "result") {
      setOutcome(ev.outcome);
    } else if (type === "end") {
      ended = true;
      if (ticker) clearInterval(ticker);
      if (ev.status) setStatus(ev.status);
      if (ev.result && ev.result.outcome) setOutcome(ev.result.outcome);
      const cancel = $("cancel");
      if (cancel) cancel.remove();
      if ($("outcome-body") && $("outcome-body").dataset.finished !== "yes") refreshOutcome();
    }
  }

  const cancel = $("cancel");
  if (cancel) {
    cancel.addEventListener("click", async () => {
      cancel.disabled = true;
      const r = await MS.api("POST", `/jobs/${jobId}/cancel`);
      if (r.status === 401) MS.needToken();
      $("stream-state").textContent = r.ok ? "cancel requested" : "cancel failed: " + brief(r.data.detail || r.data);
      if (!r.ok) cancel.disabled = false;
    });
  }

  tick();
  if (!ended && startMs !== null) ticker = setInterval(tick, 1000);
  MS.stream(`/jobs/${jobId}/events`, onEvent, (text) => { $("stream-state").textContent = text; });
})();
