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
    $("elapsed").textContent = seconds.toFixed(seconds < 10 ? 1 : 0) + " s";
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
      case "status": return (ev.status === "cancel_requested" ? "cancel requested" : ev.status) + (ev.pid ? " (worker pid " + ev.pid + ")" : "");
      case "phase": return ev.phase + (ev.scene ? " " + ev.scene : "") + (ev.head ? " on v" + ev.head : "");
      case "phase_started": return ev.phase + (ev.budget_s !== undefined ? ", " + Number(ev.budget_s).toFixed(1) + " s" : "");
      case "iteration": {
        // a phase's heartbeat has no number: it says what the phase counts instead
        const head = (ev.phase || "") + (ev.n !== undefined ? " #" + ev.n : "");
        if (ev.n !== undefined) return head + (ev.length !== undefined ? ", length " + ev.length : "");
        return [head, ...Object.entries(ev).filter(([k]) => !SKIP.has(k) && k !== "phase").map(([k, v]) => k.replace(/_/g, " ") + " " + brief(v))].join(", ");
      }
      case "repaired": return ev.message || "verified after a repair";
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
    if (type === "status" && ev.status === "cancel_requested") {
      $("stream-state").textContent = "cancel requested: the job stops at its next step";
    } else if (type === "status" && ev.status === "running") {
      setStatus("running");
      if ($("no-worker")) $("no-worker").remove();
      if (startMs === null) startMs = Date.now();
      if (!ticker && !ended) ticker = setInterval(tick, 1000);
    } else if (type === "phase" || type === "phase_started") {
      $("phase").textContent = ev.phase;
    } else if (type === "iteration" || type === "goal_reached" || type === "mcts") {
      if (ev.n !== undefined) $("iterations").textContent = String(ev.n);
      if (ev.phase) $("phase").textContent = ev.phase;
    } else if (type === "phase_finished" && ev.iterations !== undefined) {
      $("iterations").textContent = String(ev.iterations);
    } else if (type === "picture" && !ended) {
      refreshOutcome(); // the picture the worker has just rendered, with its names
    } else if (type === "result") {
      setOutcome(ev.outcome);
    } else if (type === "end") {
      ended = true;
      if (ticker) clearInterval(ticker);
      tick(); // a job shorter than a tick shows its time too
      if (ev.status) setStatus(ev.status);
      const outcome = ev.result && ev.result.outcome ? ev.result.outcome : ev.status === "cancelled" ? "cancelled" : "";
      setOutcome(outcome);
      const cancel = $("cancel");
      if (cancel) cancel.remove();
      if ($("outcome-body") && $("outcome-body").dataset.finished !== "yes") refreshOutcome();
    }
  }

  const cancel = $("cancel");
  if (cancel) {
    cancel.addEventListener("click", async () => {
      const what = root.dataset.status === "queued" ? "It has not started: it is dropped." : "It stops at its next step; what it has not committed is not kept.";
      if (!window.confirm(`Cancel job ${jobId.slice(0, 8)}? ${what}`)) return;
      cancel.disabled = true;
      const r = await MS.api("POST", `/jobs/${jobId}/cancel`);
      MS.needToken(r);
      $("stream-state").textContent = r.ok ? "cancel requested" : "cancel failed: " + brief(r.data.detail || r.data);
      if (!r.ok) cancel.disabled = false;
    });
  }

  tick();
  if (!ended && startMs !== null) ticker = setInterval(tick, 1000);
  MS.stream(`/jobs/${jobId}/events`, onEvent, (text) => { $("stream-state").textContent = text; });
})();
