// The submit page: a goal (literals picked from what the scene knows) or a goal with a
// demonstration (skills, optional parameters from the objects that fit). The API checks
// everything; its 422 messages are shown next to the field they name.
"use strict";

(() => {
  const catalog = JSON.parse(document.getElementById("catalog").textContent);
  const chosen = JSON.parse(document.getElementById("chosen").textContent);
  const $ = (id) => document.getElementById(id);
  const form = $("submit-form");
  const el = MS.el;
  let scene = null; // the chosen scene's data

  function option(value, text, selected) {
    return el("option", { value, text: text ?? value, selected: Boolean(selected) });
  }

  function objectSelect(type, cls, value, optional) {
    const fits = (scene.fits || {})[type] || [];
    const s = el("select", { class: cls, "data-type": type, title: type });
    s.append(option("", optional ? "— any " + type : "— " + type));
    for (const o of fits) s.append(option(o, o, o === value));
    return s;
  }

  // --- goal literals ----------------------------------------------------------------------
  function literalRow(lit) {
    lit = lit || {};
    const row = el("div", { class: "literal" });
    const neg = el("select", { class: "neg", title: "holds or does not hold" },
      option("", "holds"), option("not", "not", lit.negated));
    const pred = el("select", { class: "pred" });
    pred.append(option("", "— predicate"));
    for (const p of scene.predicates) pred.append(option(p.name, p.name, p.name === lit.predicate));
    const args = el("span", { class: "args" });
    const remove = el("button", { type: "button", class: "quiet", title: "remove", text: "×" });
    function fillArgs(values) {
      args.replaceChildren();
      const p = scene.predicates.find((x) => x.name === pred.value);
      if (!p) return;
      p.parameters.forEach((param, i) => args.append(objectSelect(param.type, "arg", (values || [])[i])));
    }
    pred.addEventListener("change", () => { fillArgs(); writeGoal(); });
    row.addEventListener("change", writeGoal);
    remove.addEventListener("click", () => { row.remove(); writeGoal(); });
    row.append(neg, pred, args, remove);
    fillArgs(lit.args);
    return row;
  }

  function literalText(row) {
    const pred = row.querySelector(".pred").value;
    if (!pred) return null;
    const args = Array.from(row.querySelectorAll(".arg")).map((s) => s.value);
    if (args.some((a) => !a)) return null;
    const atom = "(" + [pred, ...args].join(" ") + ")";
    return row.querySelector(".neg").value === "not" ? "(not " + atom + ")" : atom;
  }

  function writeGoal() {
    const parts = Array.from($("literals").children).map(literalText).filter(Boolean);
    $("f-goal").value = parts.length > 1 ? "(and " + parts.join(" ") + ")" : (parts[0] || "");
  }

  // "(and (p a) (not (q b)))" -> [{predicate, args, negated}], or null if it is not that.
  function parseGoal(text) {
    const tokens = text.replace(/\(/g, " ( ").replace(/\)/g, " ) ").trim().split(/\s+/).filter(Boolean);
    let i = 0;
    function list() {
      if (tokens[i] !== "(") return tokens[i++];
      i += 1;
      const out = [];
      while (i < tokens.length && tokens[i] !== ")") out.push(list());
      i += 1;
      return out;
    }
    const parsed = [];
    while (i < tokens.length) parsed.push(list());
    let items = parsed.length === 1 && Array.isArray(parsed[0]) && parsed[0][0] === "and" ? parsed[0].slice(1) : parsed;
    const out = [];
    for (const item of items) {
      if (!Array.isArray(item)) return null;
      let negated = false;
      let atom = item;
      if (item[0] === "not" && Array.isArray(item[1])) { negated = true; atom = item[1]; }
      if (!atom.length || atom.some((t) => Array.isArray(t))) return null;
      out.push({ predicate: atom[0], args: atom.slice(1), negated });
    }
    return out;
  }

  function setLiterals(lits) {
    $("literals").replaceChildren(...(lits.length ? lits : [{}]).map(literalRow));
  }

  // --- demonstration skills ---------------------------------------------------------------
  function skillRow(skill, params) {
    const row = el("div", { class: "skill" });
    const name = el("select", { class: "skill-name" });
    name.append(option("", "— skill"));
    for (const s of scene.skills) name.append(option(s.name, s.name, s.name === skill));
    const args = el("span", { class: "args" });
    const remove = el("button", { type: "button", class: "quiet", title: "remove", text: "×" });
    const error = el("span", { class: "field-error" });
    function fillArgs(values) {
      args.replaceChildren();
      const s = scene.skills.find((x) => x.name === name.value);
      if (!s) return;
      for (const p of s.parameters) {
        const select = objectSelect(p.type, "param", (values || {})[p.name], true);
        select.dataset.param = p.name;
        args.append(el("label", { class: "arg" }, p.name + " ", select));
      }
    }
    name.addEventListener("change", () => fillArgs());
    remove.addEventListener("click", () => { row.remove(); numberSkills(); });
    row.append(name, args, remove, error);
    fillArgs(params);
    return row;
  }

  function numberSkills() {
    Array.from($("skills").children).forEach((row, i) => {
      const error = row.querySelector(".field-error");
      error.dataset.errorFor = "parameters[" + i + "]";
      row.dataset.index = String(i);
    });
    // a skill's own errors (sequence[i]) go to its row as well
    Array.from($("skills").children).forEach((row, i) => {
      let seq = row.querySelector(".seq-error");
      if (!seq) { seq = el("span", { class: "field-error seq-error" }); row.append(seq); }
      seq.dataset.errorFor = "sequence[" + i + "]";
    });
  }

  function setSkills(skills, params) {
    const rows = (skills.length ? skills : [""]).map((s, i) => skillRow(s, (params || [])[i]));
    $("skills").replaceChildren(...rows);
    numberSkills();
  }

  // --- scene, scenario, kind --------------------------------------------------------------
  function kind() {
    return form.querySelector('input[name="kind"]:checked').value;
  }

  function showKind() {
    $("demo-fields").hidden = kind() !== "demonstration";
  }

  function chooseScene(name) {
    scene = catalog.scenes[name];
    $("f-scene").value = name;
    const domain = $("f-domain");
    domain.replaceChildren(option("", scene.default_domain + " (the scene's default)"));
    for (const d of scene.domains) if (d !== scene.default_domain) domain.append(option(d, d, d === chosen.domain));
    const variant = $("f-variant");
    variant.replaceChildren(option("", "base scene"));
    for (const v of scene.variants) variant.append(option(v.name, v.name + (v.description ? " — " + v.description : "")));
    const scenario = $("f-scenario");
    scenario.replaceChildren(option("", "—"));
    for (const sc of catalog.scenarios.filter((s) => s.scene === name)) scenario.append(option(sc.id, sc.id + ": " + sc.title));
    scenario.disabled = scenario.options.length === 1;
    setLiterals([]);
    setSkills([]);
    writeGoal();
  }

  function chooseScenario(id) {
    const sc = catalog.scenarios.find((s) => s.id === id);
    if (!sc) return;
    $("f-scenario").value = id;
    $("f-variant").value = sc.variant || "";
    $("f-goal").value = sc.goal;
    setLiterals(parseGoal(sc.goal) || []);
    setSkills(sc.sequence, sc.parameters);
    if (kind() === "demonstration") $("f-method").value = "OD";
  }

  function body() {
    const out = { scene: $("f-scene").value, goal: $("f-goal").value.trim(), method: $("f-method").value };
    if ($("f-domain").value) out.domain = $("f-domain").value;
    if ($("f-variant").value) out.variant = $("f-variant").value;
    const budget = $("f-budget").value.trim();
    if (budget !== "") out.budget_s = Number(budget);
    const seed = $("f-seed").value.trim();
    if (seed !== "") out.seed = Number(seed);
    if (kind() === "demonstration") {
      const rows = Array.from($("skills").children);
      out.sequence = rows.map((r) => r.querySelector(".skill-name").value);
      out.parameters = rows.map((r) => {
        const p = {};
        r.querySelectorAll(".param").forEach((s) => { if (s.value) p[s.dataset.param] = s.value; });
        return p;
      });
    }
    return out;
  }

  async function submit(e) {
    e.preventDefault();
    MS.showErrors(form, {});
    const button = $("submit-button");
    button.disabled = true;
    const path = kind() === "demonstration" ? "/demonstrations" : "/goals";
    const r = await MS.api("POST", path, body());
    button.disabled = false;
    if (r.status === 202) {
      window.location.assign("/ui/jobs/" + r.data.job_id);
      return;
    }
    MS.needToken(r);
    const detail = r.data && typeof r.data === "object" ? r.data.detail : r.data;
    MS.showErrors(form, MS.fieldErrors(detail || "the service answered " + r.status));
  }

  // --- wiring ------------------------------------------------------------------------------
  for (const name of Object.keys(catalog.scenes)) {
    const s = catalog.scenes[name];
    $("f-scene").append(option(name, name + (s.kind === "pybullet" ? " (simulated)" : " (physics-free)")));
  }
  $("f-scene").addEventListener("change", (e) => chooseScene(e.target.value));
  $("f-scenario").addEventListener("change", (e) => chooseScenario(e.target.value));
  $("add-literal").addEventListener("click", () => $("literals").append(literalRow()));
  $("add-skill").addEventListener("click", () => { $("skills").append(skillRow()); numberSkills(); });
  $("f-goal").addEventListener("change", () => {
    const lits = parseGoal($("f-goal").value);
    if (lits && lits.every((l) => scene.predicates.some((p) => p.name === l.predicate))) {
      const text = $("f-goal").value;
      setLiterals(lits);
      $("f-goal").value = text; // keep what was typed (rows may not hold every object)
    }
  });
  form.querySelectorAll('input[name="kind"]').forEach((r) => r.addEventListener("change", () => {
    showKind();
    if (kind() === "demonstration") $("f-method").value = "OD";
  }));
  form.addEventListener("submit", submit);

  if (chosen.kind === "demonstration") form.querySelector('input[value="demonstration"]').checked = true;
  const fromScenario = catalog.scenarios.find((s) => s.id === chosen.scenario);
  const first = chosen.scene && catalog.scenes[chosen.scene] ? chosen.scene
    : fromScenario ? fromScenario.scene : Object.keys(catalog.scenes)[0];
  chooseScene(first);
  if (chosen.domain) $("f-domain").value = chosen.domain;
  showKind();
  if (kind() === "demonstration") $("f-method").value = "OD";
  if (fromScenario) chooseScenario(fromScenario.id);
})();
