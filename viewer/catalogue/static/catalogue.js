// The SkillMotion catalogue page: cards, faceted filters, previews and the command for a selection.
// Plain JavaScript on a canvas, no third-party code: the page opens from disk (file://) or any static
// server. data.js calls SKM.load(doc); each preview file previews/N.js calls SKM.preview(N, base64).
"use strict";

const SKM = (() => {
  const PAGE = 60;  // cards added at a time (the rest come as the list is scrolled)
  const DURATIONS = [[0, 2, "< 2 s"], [2, 5, "2-5 s"], [5, 10, "5-10 s"], [10, 30, "10-30 s"], [30, 1e9, ">= 30 s"]];
  const FACETS = [
    ["status", "status"], ["tracker", "tracker evidence"], ["flags", "quality flags"], ["source", "source"],
    ["dataset", "dataset"], ["duration", "duration"], ["label", "label"],
  ];
  const SHOWN_VALUES = 12;  // facet values listed before "more"
  const state = {
    doc: null, assets: [], byN: new Map(), chosen: {}, search: "", sort: "id", matches: [], shown: 0,
    selected: [], cards: new Map(), previews: new Map(), waiting: new Map(), expanded: new Set(),
    timing: {}, copied: null,
  };
  const $ = (id) => document.getElementById(id);
  const el = (tag, cls, text) => {
    const e = document.createElement(tag);
    if (cls) e.className = cls;
    if (text !== undefined) e.textContent = text;
    return e;
  };
  const fmt = (x, digits = 3) => (x === null || x === undefined ? "-" : Number(x).toFixed(digits));

  // ------------------------------------------------------------------ facets and filtering
  function facetValues(a) {
    const bucket = DURATIONS.find(([lo, hi]) => a.duration >= lo && a.duration < hi);
    return {
      status: [a.status],
      tracker: a.trackers.length ? a.trackers.map((t) => `${t.tracker}: ${t.result}`) : ["no evidence"],
      flags: a.flags.length ? a.flags : ["no flags"],
      source: [a.source],
      dataset: [a.dataset || "(none)"],
      duration: [bucket ? bucket[2] : "?"],
      label: [a.label],
    };
  }

  function prepare(a) {
    a.facets = facetValues(a);
    a.text = [a.id, a.label, ...a.aliases, a.dataset, a.source].join(" ").toLowerCase();
    const errs = a.trackers.map((t) => t.mean).filter((x) => x !== null);
    a.error = errs.length ? Math.min(...errs) : Infinity;
    return a;
  }

  function passes(a, skip) {
    if (state.search && !state.search.split(/\s+/).every((w) => a.text.includes(w))) return false;
    for (const [key] of FACETS) {
      if (key === skip) continue;
      const chosen = state.chosen[key];
      if (chosen && chosen.size && !a.facets[key].some((v) => chosen.has(v))) return false;
    }
    return true;
  }

  const SORTS = {
    id: (a, b) => (a.id < b.id ? -1 : a.id > b.id ? 1 : 0),
    label: (a, b) => a.label.localeCompare(b.label) || SORTS.id(a, b),
    duration: (a, b) => b.duration - a.duration || SORTS.id(a, b),
    error: (a, b) => a.error - b.error || SORTS.id(a, b),
    status: (a, b) => a.status.localeCompare(b.status) || SORTS.id(a, b),
    flags: (a, b) => b.flags.length - a.flags.length || SORTS.id(a, b),
  };

  function counts(key) {
    const out = new Map();
    for (const a of state.assets) {
      if (!passes(a, key)) continue;
      for (const v of a.facets[key]) out.set(v, (out.get(v) || 0) + 1);
    }
    return out;
  }

  function apply() {
    const t0 = performance.now();
    state.matches = state.assets.filter((a) => passes(a, null)).sort(SORTS[state.sort]);
    renderFacets();
    state.shown = 0;
    $("cards").replaceChildren();
    showMore();
    $("count").textContent = `${state.matches.length} of ${state.assets.length} assets`;
    state.timing.filter_ms = performance.now() - t0;
    return state.timing.filter_ms;
  }

  function renderFacets() {
    const nav = $("facets");
    nav.replaceChildren();
    for (const [key, title] of FACETS) {
      const all = new Map();
      for (const a of state.assets) for (const v of a.facets[key]) all.set(v, 0);
      const n = counts(key);
      const values = [...all.keys()].sort((x, y) => (n.get(y) || 0) - (n.get(x) || 0) || String(x).localeCompare(y));
      const box = el("div", "facet");
      box.dataset.facet = key;
      box.append(el("h3", "", title));
      const chosen = state.chosen[key] || new Set();
      const limit = state.expanded.has(key) ? values.length : SHOWN_VALUES;
      for (const v of values.slice(0, limit)) {
        const label = el("label", (n.get(v) || 0) ? "" : "zero");
        const box2 = el("input");
        box2.type = "checkbox";
        box2.checked = chosen.has(v);
        box2.dataset.value = v;
        box2.addEventListener("change", () => toggleFacet(key, v, box2.checked));
        label.append(box2, el("span", "", v), el("span", "n", String(n.get(v) || 0)));
        box.append(label);
      }
      if (values.length > limit) {
        const more = el("button", "more-values", `${values.length - limit} more`);
        more.addEventListener("click", () => { state.expanded.add(key); renderFacets(); });
        box.append(more);
      }
      nav.append(box);
    }
  }

  function toggleFacet(key, value, on) {
    const set = state.chosen[key] || (state.chosen[key] = new Set());
    if (on) set.add(value); else set.delete(value);
    apply();
  }

  // ------------------------------------------------------------------ cards
  function showMore() {
    const next = state.matches.slice(state.shown, state.shown + PAGE);
    const box = $("cards");
    for (const a of next) box.append(card(a));
    state.shown += next.length;
    $("more").textContent = state.shown < state.matches.length ? `showing ${state.shown}; scroll for more` : "";
  }

  function card(a) {
    let c = state.cards.get(a.n);
    if (c) {
      c.classList.toggle("selected", state.selected.includes(a.id));
      return c;
    }
    c = el("article", "card");
    c.dataset.n = a.n;
    c.dataset.id = a.id;
    c.append(previewBox(a), info(a));
    state.cards.set(a.n, c);
    c.classList.toggle("selected", state.selected.includes(a.id));
    return c;
  }

  function info(a) {
    const box = el("div", "info");
    const id = el("div", "id");
    const pick = el("input");
    pick.type = "checkbox";
    pick.className = "pick";
    pick.checked = state.selected.includes(a.id);
    pick.title = "select for the command";
    pick.addEventListener("change", () => select(a, pick.checked));
    id.append(pick, el("span", "", a.id));
    const label = el("div", "label", a.label + " ");
    if (a.aliases.length) label.append(el("span", "alias", `(${a.aliases.join(", ")})`));
    const meta = el("div", "meta",
      `${a.dataset || "no dataset"} · ${a.licence || "no licence"} · ${a.source} · ${fmt(a.duration, 2)} s @ ${a.fps} fps`);
    const status = el("div", "");
    status.append(el("span", `badge st-${a.status}`, a.status));
    if (a.codes.length) status.append(" ", el("span", "meta", a.codes.join(" ")));
    box.append(id, label, meta, status);
    if (a.reasons) {
      const r = el("div", "reason", a.reasons);
      r.title = a.reasons;
      box.append(r);
    }
    if (a.trackers.length) box.append(trackerTable(a));
    const flags = el("div", "flags");
    if (a.flags.length) {
      a.flags.forEach((f) => {
        const chip = el("span", "flag", f.replace("_", " "));
        chip.title = a.flag_notes.filter((m) => m).join("\n");
        flags.append(chip);
      });
    } else flags.append(el("span", "clean", "no quality flags"));
    box.append(flags);
    if (a.composition) box.append(compositionTable(a.composition));
    if (a.runs && a.runs.length) {
      const runs = el("div", "runs", "runs: ");
      a.runs.forEach((href) => {
        const link = el("a", "", href.split("/").pop());
        link.href = href;
        runs.append(link);
      });
      box.append(runs);
    }
    return box;
  }

  function table(head, rows) {
    const t = el("table");
    const hr = el("tr");
    head.forEach((h) => hr.append(el("th", "", h)));
    t.append(hr);
    rows.forEach((cells) => {
      const tr = el("tr");
      cells.forEach(([text, cls]) => tr.append(el("td", cls || "", text)));
      t.append(tr);
    });
    return t;
  }

  function trackerTable(a) {
    return table(["tracker", "gate", "mean err", "peak err", "exit"], a.trackers.map((t) => [
      [t.tracker], [t.result === "warn" ? "pass*" : t.result, `r-${t.result}`], [fmt(t.mean)], [fmt(t.peak)],
      [t.exit === null ? "-" : `frame ${t.exit}`],
    ]));
  }

  function compositionTable(comp) {
    const d = el("details");
    d.append(el("summary", "", `composed (${comp.method}): ${comp.segments.length} segments, ` +
      `${comp.boundaries.length} boundaries`));
    d.append(table(["segment", "kind", "frames", "asset"], comp.segments.map((s) => [
      [s.name], [s.kind], [`${s.start}-${s.end}`], [s.asset || "-"]])));
    d.append(table(["boundary", "decision", "d", "risk"], comp.boundaries.map((b) => [
      [`${b.from} → ${b.to}`], [b.decision], [fmt(b.d)], [fmt(b.risk)]])));
    return d;
  }

  // ------------------------------------------------------------------ previews
  function previewBox(a) {
    const box = el("div", "preview");
    const canvas = el("canvas");
    canvas.width = 150;
    canvas.height = 150;
    const scrub = el("input");
    scrub.type = "range";
    scrub.min = 0;
    scrub.step = "any";
    scrub.value = 0;
    const time = el("span", "t", a.preview ? "hover or click to play" : "no preview");
    box.append(canvas, scrub, time);
    if (!a.preview) return box;
    const view = { a, canvas, scrub, time, t: 0, playing: false, pinned: false, last: null };
    scrub.max = (a.preview.frames - 1) / a.preview.fps;
    canvas.addEventListener("mouseenter", () => play(view, true));
    canvas.addEventListener("mouseleave", () => { if (!view.pinned) play(view, false); });
    canvas.addEventListener("click", () => { view.pinned = !view.playing || !view.pinned; play(view, view.pinned); });
    scrub.addEventListener("input", () => { view.t = Number(scrub.value); draw(view); });
    box.view = view;
    observer.observe(canvas);
    canvas.view = view;
    return box;
  }

  const observer = new IntersectionObserver((items) => {
    for (const item of items) {
      if (!item.isIntersecting) continue;
      observer.unobserve(item.target);
      const view = item.target.view;
      loadPreview(view.a.n).then(() => draw(view));
    }
  }, { rootMargin: "200px" });

  function loadPreview(n) {
    if (state.previews.has(n)) return Promise.resolve(state.previews.get(n));
    if (!state.waiting.has(n)) {
      state.waiting.set(n, new Promise((resolve, reject) => {
        const s = document.createElement("script");
        s.src = `previews/${n}.js`;
        s.onerror = () => reject(new Error(`preview ${n} missing`));
        s.addEventListener("load", () => resolve(state.previews.get(n)));
        document.head.append(s);
      }));
    }
    return state.waiting.get(n);
  }

  function preview(n, b64) {  // called by previews/N.js
    const bytes = Uint8Array.from(atob(b64), (ch) => ch.charCodeAt(0));
    const view = new DataView(bytes.buffer);
    const out = new Float32Array(bytes.length / 2);
    for (let i = 0; i < out.length; i++) out[i] = view.getInt16(2 * i, true) / 1000;
    state.previews.set(n, out);
  }

  function play(view, on) {
    view.playing = on;
    if (!on) return;
    loadPreview(view.a.n).then(() => {
      const tick = (now) => {
        if (!view.playing) { view.last = null; return; }
        if (view.last !== null) {
          const end = (view.a.preview.frames - 1) / view.a.preview.fps;
          view.t = end > 0 ? (view.t + (now - view.last) / 1000) % end : 0;
        }
        view.last = now;
        draw(view);
        requestAnimationFrame(tick);
      };
      requestAnimationFrame(tick);
    });
  }

  function frameAt(view) {  // the points at time t, interpolated between the stored frames
    const pts = state.previews.get(view.a.n);
    const P = state.doc.skeleton.points.length;
    const F = view.a.preview.frames;
    const x = Math.min(view.t * view.a.preview.fps, F - 1);
    const i = Math.floor(x), j = Math.min(i + 1, F - 1), w = x - i;
    const out = new Float32Array(3 * P);
    for (let k = 0; k < 3 * P; k++) out[k] = pts[i * 3 * P + k] * (1 - w) + pts[j * 3 * P + k] * w;
    return out;
  }

  const AZ = -2.3, EL = 0.35;  // the camera looks at the robot's front-left, a little from above
  function draw(view) {
    if (!state.previews.has(view.a.n)) return;
    const { canvas } = view;
    const g = canvas.getContext("2d");
    const W = canvas.width, H = canvas.height, s = H / 1.6;
    const p = frameAt(view);
    const cx = p[0], cy = p[1];  // follow the pelvis over the floor
    const rx = -Math.sin(AZ), ry = Math.cos(AZ), fx = Math.cos(AZ), fy = Math.sin(AZ);
    const proj = (x, y, z) => {
      const dx = x - cx, dy = y - cy, depth = dx * fx + dy * fy;
      return [W / 2 + s * (dx * rx + dy * ry), H - 16 - s * (z * Math.cos(EL) - depth * Math.sin(EL)), depth];
    };
    g.clearRect(0, 0, W, H);
    g.strokeStyle = "#cfd6df";
    g.lineWidth = 1;
    const step = 0.5, gx = Math.floor(cx / step) * step, gy = Math.floor(cy / step) * step;
    for (let k = -3; k <= 3; k++) {
      line(g, proj(gx + k * step, gy - 1.5, 0), proj(gx + k * step, gy + 1.5, 0));
      line(g, proj(gx - 1.5, gy + k * step, 0), proj(gx + 1.5, gy + k * step, 0));
    }
    const names = state.doc.skeleton.points;
    const q = names.map((_, k) => proj(p[3 * k], p[3 * k + 1], p[3 * k + 2]));
    const bones = state.doc.skeleton.bones.map(([a, b]) => [a, b, (q[a][2] + q[b][2]) / 2])
      .sort((u, v) => u[2] - v[2]);
    g.lineCap = "round";
    for (const [a, b] of bones) {
      const side = names[b].startsWith("l_") ? "#2e6bd8" : names[b].startsWith("r_") ? "#e07b24" : "#3b4352";
      g.strokeStyle = side;
      g.lineWidth = names[b] === "head" ? 7 : 3.5;
      line(g, q[a], q[b]);
    }
    view.time.textContent = `${view.t.toFixed(2)} s / ${((view.a.preview.frames - 1) / view.a.preview.fps).toFixed(2)} s`;
    view.scrub.value = view.t;
  }

  function line(g, a, b) {
    g.beginPath();
    g.moveTo(a[0], a[1]);
    g.lineTo(b[0], b[1]);
    g.stroke();
  }

  // ------------------------------------------------------------------ selection to command
  function select(a, on) {
    state.selected = state.selected.filter((id) => id !== a.id);
    if (on) state.selected.push(a.id);
    const c = state.cards.get(a.n);
    if (c) {
      c.classList.toggle("selected", on);
      c.querySelector(".pick").checked = on;
    }
    updateCommand();
  }

  function selectMany(assets, on) {
    const have = new Set(state.selected);
    if (on) assets.forEach((a) => { if (!have.has(a.id)) { have.add(a.id); state.selected.push(a.id); } });
    else { state.selected = []; have.clear(); }
    for (const c of state.cards.values()) {
      const picked = have.has(c.dataset.id);
      c.classList.toggle("selected", picked);
      c.querySelector(".pick").checked = picked;
    }
    updateCommand();
  }

  const quote = (s) => (/^[A-Za-z0-9_./:=,@%+-]+$/.test(s) ? s : `'${s.replace(/'/g, "'\\''")}'`);
  const globEscape = (s) => s.replace(/[[*?]/g, (ch) => `[${ch}]`);

  function commonGlob(ids) {  // 'prefix*' when it selects exactly these ids in the whole library, else null
    if (ids.length < 2) return null;
    let prefix = ids[0];
    for (const id of ids) while (!id.startsWith(prefix)) prefix = prefix.slice(0, -1);
    if (!prefix || /[[*?]/.test(prefix)) return null;
    const wanted = new Set(ids);
    const matched = state.assets.filter((a) => a.id.startsWith(prefix));
    return matched.length === wanted.size && matched.every((a) => wanted.has(a.id)) ? `${prefix}*` : null;
  }

  function command(kind, ids) {
    const lib = quote(state.doc.library);
    const byId = new Map(state.assets.map((a) => [a.id, a]));
    const runnable = ids.filter((id) => ["admitted", "repaired"].includes(byId.get(id).status));
    if (kind === "run") {
      const glob = runnable.length === ids.length ? commonGlob(ids) : null;
      const picks = glob ? [glob] : runnable.map(globEscape);
      const note = runnable.length < ids.length
        ? `${ids.length - runnable.length} not admitted left out: run executes admitted and repaired assets only` : "";
      return [runnable.length ? `skillmotion run ${lib} ${picks.map((p) => `--select ${quote(p)}`).join(" ")}` : "",
        note];
    }
    if (kind === "compose") {
      const labels = ids.map((id) => byId.get(id).label);
      return [`skillmotion compose --library ${lib} --plan ${quote(labels.join(","))} -o composed.skm.zip`,
        "composes the selected assets' labels in the order selected"];
    }
    const glob = commonGlob(ids);
    const quarantined = ids.some((id) => byId.get(id).status === "quarantined");
    if (glob) {
      return [`skillmotion export ${lib} --select ${quote(glob)} --format beyondmimic-npz -o export/` +
        (quarantined ? " --include-quarantined" : ""), ""];
    }
    return [`skillmotion export --library ${lib} ${ids.map(quote).join(" ")} --format beyondmimic-npz -o export/`, ""];
  }

  function updateCommand() {
    const ids = state.selected;
    $("selected").textContent = `${ids.length} selected`;
    const [text, note] = ids.length ? command($("command-kind").value, ids) : ["", "select assets to get a command"];
    $("command").value = text;
    $("command-note").textContent = note;
  }

  async function copy() {
    const text = $("command").value;
    state.copied = text;
    try {
      await navigator.clipboard.writeText(text);
    } catch (err) {  // no clipboard permission (some file:// pages): select the text for Ctrl+C instead
      $("command").select();
      document.execCommand("copy");
    }
    $("copy").textContent = "copied";
    setTimeout(() => { $("copy").textContent = "copy"; }, 1200);
  }

  // ------------------------------------------------------------------ start
  function load(doc) {
    const t0 = performance.now();
    state.doc = doc;
    state.assets = doc.assets.map(prepare);
    state.assets.forEach((a) => state.byN.set(a.n, a));
    $("library").textContent = doc.library;
    $("search").addEventListener("input", (e) => { state.search = e.target.value.trim().toLowerCase(); apply(); });
    $("sort").addEventListener("change", (e) => { state.sort = e.target.value; apply(); });
    $("command-kind").addEventListener("change", updateCommand);
    $("copy").addEventListener("click", copy);
    $("select-all").addEventListener("click", () => selectMany(state.matches, true));
    $("select-none").addEventListener("click", () => selectMany(state.assets, false));
    new IntersectionObserver((items) => {
      if (items.some((i) => i.isIntersecting) && state.shown < state.matches.length) showMore();
    }).observe($("more"));
    apply();
    updateCommand();
    state.timing.render_ms = performance.now() - t0;
    state.timing.loaded_ms = performance.now();  // since navigation started: data.js parsed, first cards shown
  }

  return { load, preview, apply, state, command, toggleFacet, select, loadPreview };
})();
