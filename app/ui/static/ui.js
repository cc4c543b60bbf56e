// metaskill web UI: what every page shares. A signed-in browser is known by its session cookie
// (HttpOnly: scripts never see it); every write the pages make goes through `MS.api`, which
// repeats the session's CSRF token (from the page's <meta name="csrf-token">).
"use strict";

const MS = (() => {
  function csrfToken() {
    const meta = document.querySelector('meta[name="csrf-token"]');
    return meta ? meta.getAttribute("content") || "" : "";
  }

  // The headers a request of `method` needs: the CSRF token for a change.
  function authHeaders(method) {
    const reading = method === "GET" || method === "HEAD";
    const csrf = reading ? "" : csrfToken();
    return csrf ? { "X-CSRF-Token": csrf } : {};
  }

  // fetch (same-origin, with the session cookie); resolves to {status, ok, data} (data: parsed JSON, or text).
  async function api(method, url, body) {
    const headers = { Accept: "application/json", ...authHeaders(method) };
    const init = { method, headers, credentials: "same-origin" };
    if (body !== undefined) {
      headers["Content-Type"] = "application/json";
      init.body = JSON.stringify(body);
    }
    let response;
    try {
      response = await fetch(url, init);
    } catch (e) {
      return { status: 0, ok: false, data: { detail: "the service does not answer (" + e.message + ")" } };
    }
    const type = response.headers.get("content-type") || "";
    const data = type.includes("json") ? await response.json() : await response.text();
    return { status: response.status, ok: response.ok, data, headers: response.headers };
  }

  // Server-Sent Events over fetch (so that a lost connection resumes with Last-Event-ID and
  // the page hears why a stream was refused, which EventSource does not tell):
  // calls onEvent(id, type, data) per event; reconnects with Last-Event-ID until the stream
  // sends `end` or `stop()` is called. onState(text) hears about the connection.
  function stream(url, onEvent, onState) {
    let lastId = null;
    let stopped = false;
    let controller = null;
    let retryMs = 2000;

    function dispatch(block) {
      let id = null, type = "message", data = "";
      for (const line of block.split("\n")) {
        if (line.startsWith(":")) continue;
        const colon = line.indexOf(":");
        const field = colon < 0 ? line : line.slice(0, colon);
        const value = colon < 0 ? "" : line.slice(colon + 1).replace(/^ /, "");
        if (field === "id") id = value;
        else if (field === "event") type = value;
        else if (field === "data") data += (data ? "\n" : "") + value;
        else if (field === "retry" && /^\d+$/.test(value)) retryMs = Number(value);
      }
      if (!data) return false;
      if (id !== null) lastId = id;
      let parsed;
      try { parsed = JSON.parse(data); } catch (e) { parsed = { text: data }; }
      onEvent(id === null ? null : Number(id), type, parsed);
      return type === "end";
    }

    async function connect() {
      while (!stopped) {
        controller = new AbortController();
        const headers = { Accept: "text/event-stream", ...authHeaders("GET") };
        if (lastId !== null) headers["Last-Event-ID"] = String(lastId);
        try {
          const response = await fetch(url, { headers, signal: controller.signal, cache: "no-store" });
          if (!response.ok) {
            onState("the event stream answered " + response.status + (response.status === 401 ? ": sign in again" : ""));
            if (response.status === 404 || response.status === 401 || response.status === 422) return;
          } else {
            onState("live");
            const reader = response.body.getReader();
            const decoder = new TextDecoder();
            let buffer = "";
            for (;;) {
              const { value, done } = await reader.read();
              if (done) break;
              buffer += decoder.decode(value, { stream: true }).replace(/\r\n?/g, "\n");
              let cut;
              while ((cut = buffer.indexOf("\n\n")) >= 0) {
                const block = buffer.slice(0, cut);
                buffer = buffer.slice(cut + 2);
                if (dispatch(block)) { stopped = true; onState("finished"); return; }
              }
            }
          }
        } catch (e) {
          if (stopped) return;
          onState("connection lost; reconnecting…");
        }
        if (!stopped) await new Promise((r) => setTimeout(r, retryMs));
      }
    }

    connect();
    return { stop() { stopped = true; if (controller) controller.abort(); } };
  }

  // The API's error detail as {field: message}: FastAPI's list of field errors (loc), or
  // our "field: message" strings (field may be e.g. parameters[1]).
  function fieldErrors(detail) {
    const out = {};
    if (Array.isArray(detail)) {
      for (const e of detail) {
        const loc = (e.loc || []).filter((p) => p !== "body");
        let field = loc.length ? String(loc[0]) : "_form";
        if (loc.length > 1 && typeof loc[1] === "number") field += "[" + loc[1] + "]";
        out[field] = (out[field] ? out[field] + "; " : "") + e.msg;
      }
      return out;
    }
    const text = String(detail || "");
    const m = /^([a-z_]+(?:\[\d+\])?): (.*)$/s.exec(text);
    if (m) out[m[1]] = m[2]; else out._form = text;
    return out;
  }

  // Show errors next to the elements marked data-error-for (field[i] falls back to field).
  function showErrors(root, errors) {
    root.querySelectorAll("[data-error-for]").forEach((el) => { el.textContent = ""; });
    root.querySelectorAll(".has-error").forEach((el) => el.classList.remove("has-error"));
    for (const [field, message] of Object.entries(errors)) {
      const base = field.replace(/\[\d+\]$/, "");
      const target = root.querySelector(`[data-error-for="${CSS.escape(field)}"]`)
        || root.querySelector(`[data-error-for="${CSS.escape(base)}"]`)
        || root.querySelector('[data-error-for="_form"]');
      if (target) {
        target.textContent = (target.textContent ? target.textContent + "; " : "") + (field === base ? message : field + ": " + message);
        const holder = target.closest("label, fieldset, .skill, .literal");
        if (holder) holder.classList.add("has-error");
      }
    }
  }

  function el(tag, attrs, ...children) {
    const node = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (v === null || v === undefined || v === false) continue;
      if (k === "text") node.textContent = v;
      else if (k === "class") node.className = v;
      else node.setAttribute(k, v === true ? "" : v);
    }
    for (const c of children) if (c !== null && c !== undefined) node.append(c);
    return node;
  }

  // A 401 from a change: the page's sign-in link says so.
  // After a refused change: a 401 asks to sign in, a 403 for a role says which role it needs.
  function needToken(r) {
    const state = document.getElementById("auth-state");
    if (!state || !r || (r.status !== 401 && r.status !== 403)) return;
    const detail = r.data && typeof r.data === "object" ? r.data.detail : "";
    if (r.status === 401) {
      state.textContent = "sign in to do this";
    } else if (typeof detail === "string" && detail.includes("role")) {
      state.textContent = "not allowed: " + detail + " (sign in as another user)";
    } else {
      return;
    }
    state.classList.add("warn");
  }

  // Names on a picture that would overlap are lifted (with a leader line to their place),
  // the lowest first.
  function declutter(root) {
    (root || document).querySelectorAll(".pic-frame").forEach((frame) => {
      const labels = Array.from(frame.querySelectorAll(".label"));
      const box = frame.getBoundingClientRect();
      labels.forEach((l) => {
        const text = l.querySelector("b");
        text.style.bottom = ""; text.style.transform = "";
        l.querySelector("u").style.height = "";
        const r = text.getBoundingClientRect(); // a name at the edge stays inside the picture
        const dx = r.left < box.left ? box.left - r.left : r.right > box.right ? box.right - r.right : 0;
        if (dx) text.style.transform = `translateX(calc(-50% + ${dx}px))`;
      });
      const anchors = labels.map((l) => ({ label: l, y: l.getBoundingClientRect().top }));
      anchors.sort((a, b) => b.y - a.y);
      const placed = [];
      for (const { label } of anchors) {
        const text = label.querySelector("b");
        const base = 6;
        let lift = 0;
        for (let tries = 0; tries < 30; tries += 1) {
          text.style.bottom = base + lift + "px";
          const r = text.getBoundingClientRect();
          const hit = placed.find((p) => r.left < p.right && r.right > p.left && r.top < p.bottom + 1 && r.bottom > p.top - 1);
          if (!hit) break;
          lift += Math.max(2, r.bottom - hit.top + 2);
        }
        label.querySelector("u").style.height = base + lift + "px";
        placed.push(text.getBoundingClientRect());
      }
    });
  }

  function whenPicturesLoad(root) {
    (root || document).querySelectorAll(".pic-frame img").forEach((img) => {
      if (img.complete) declutter(img.parentElement.parentElement);
      else img.addEventListener("load", () => declutter(img.parentElement.parentElement));
    });
  }

  let resizeTimer = null;
  window.addEventListener("resize", () => {
    clearTimeout(resizeTimer);
    resizeTimer = setTimeout(() => declutter(document), 150);
  });
  document.addEventListener("DOMContentLoaded", () => { whenPicturesLoad(document); });
  return { api, stream, fieldErrors, showErrors, el, needToken, authHeaders, whenPicturesLoad };
})();
