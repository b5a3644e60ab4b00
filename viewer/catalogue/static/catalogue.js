// The SkillMotion catalogue page: cards, faceted filters, previews and the command for a selection.
// Plain JavaScript on a canvas, no third-party code: the page opens from disk (file://) or any static
// server. data.js calls SKM.load(doc); each preview file previews/N.js calls SKM.preview(N, base64).
"use strict";

const SKM = (() => {
  const started = performance.now();  // this script runs: the page before it is parsed
  const CARD_W = 330, CARD_H = 170, GAP = 10;  // a card's least width and height (catalogue.css), the grid's gap
  const DURATIONS = [[0, 2, "< 2 s"], [2, 5, "2-5 s"], [5, 10, "5-10 s"], [10, 30, "10-30 s"], [30, 1e9, ">= 30 s"]];
  const FACETS = [
    ["status", "status"], ["tracker", "tracker evidence"], ["flags", "quality flags"], ["source", "source"],
    ["dataset", "dataset"], ["duration", "duration"], ["label", "label"],
  ];
  const SHOWN_VALUES = 12;  // facet values listed before "more"
  const state = {
    doc: null, assets: [], byN: new Map(), chosen: {}, search: "", sort: "id", matches: [], shown: 0,
    selected: [], cards: new Map(), previews: new Map(), waiting: new Map(), timing: {}, copied: null,
  };
  // The filter's columns, built once at load: per facet its values and, per asset, the numbers of its values
  // (offsets into one Int32Array), the chosen values as a mask, the lower-cased search keys, and one order of
  // asset numbers per sort key. A filter is then one pass over integers in the sort's order: nothing is sorted,
  // parsed or lower-cased while filtering.
  const cols = { values: [], offsets: [], ids: [], masks: [], chosen: [], tallies: [], shownTally: [], text: [],
    orders: new Map() };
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
    return [
      [a.status],
      a.trackers.length ? a.trackers.map((t) => `${t.tracker}: ${t.result}`) : ["no evidence"],
      a.flags.length ? a.flags : ["no flags"],
      [a.source],
      [a.dataset || "(none)"],
      [bucket ? bucket[2] : "?"],
      [a.label],
    ];
  }

  function prepare(a) {
    const errs = a.trackers.map((t) => t.mean).filter((x) => x !== null);
    a.error = errs.length ? Math.min(...errs) : Infinity;
    return a;
  }

  function buildColumns() {  // one pass over the assets; then each facet's values numbered by their count
    const as = state.assets, N = as.length, K = FACETS.length;
    const numbers = FACETS.map(() => new Map()), seen = FACETS.map(() => []), counts = FACETS.map(() => []);
    const raw = FACETS.map(() => []);
    cols.offsets = FACETS.map(() => new Int32Array(N + 1));
    cols.text = new Array(N);
    for (let i = 0; i < N; i++) {
      const a = as[i], vs = facetValues(a);
      for (let k = 0; k < K; k++) {
        const number = numbers[k];
        for (const v of vs[k]) {
          let j = number.get(v);
          if (j === undefined) { j = seen[k].length; number.set(v, j); seen[k].push(v); counts[k].push(0); }
          counts[k][j]++;
          raw[k].push(j);
        }
        cols.offsets[k][i + 1] = raw[k].length;
      }
      cols.text[i] = `${a.id} ${a.label} ${a.aliases.join(" ")} ${a.dataset} ${a.source}`.toLowerCase();
    }
    for (let k = 0; k < K; k++) {  // values in the order of their count over the whole library
      const c = counts[k], s = seen[k];
      const byCount = [...s.keys()].sort((x, y) => c[y] - c[x] || collator.compare(String(s[x]), String(s[y])));
      const renumber = new Int32Array(s.length);
      byCount.forEach((j, r) => { renumber[j] = r; });
      cols.values[k] = byCount.map((j) => s[j]);
      const ids = cols.ids[k] = new Int32Array(raw[k].length);
      for (let r = 0; r < ids.length; r++) ids[r] = renumber[raw[k][r]];
      cols.masks[k] = new Uint8Array(s.length);
      cols.chosen[k] = 0;
      cols.tallies[k] = new Int32Array(s.length);
      cols.shownTally[k] = new Int32Array(s.length).fill(-1);
    }
  }

  const collator = new Intl.Collator();
  const SORTS = {
    id: (a, b) => (a.id < b.id ? -1 : a.id > b.id ? 1 : 0),
    label: (a, b) => collator.compare(a.label, b.label) || SORTS.id(a, b),
    duration: (a, b) => b.duration - a.duration || SORTS.id(a, b),
    error: (a, b) => a.error - b.error || SORTS.id(a, b),
    status: (a, b) => collator.compare(a.status, b.status) || SORTS.id(a, b),
    flags: (a, b) => b.flags.length - a.flags.length || SORTS.id(a, b),
  };

  function order(key) {  // the asset numbers in the order of `key`, sorted once and kept
    let o = cols.orders.get(key);
    if (!o) {
      const compare = SORTS[key] || SORTS.id;
      const as = state.assets;
      o = Int32Array.from([...as.keys()].sort((i, j) => compare(as[i], as[j])));
      cols.orders.set(key, o);
    }
    return o;
  }

  function apply() {
    // one pass: an asset every choice admits counts in every facet and matches; one that misses a single
    // facet's choice counts in that facet alone (facet counts say what choosing there would give)
    const t0 = performance.now();
    const words = state.search ? state.search.split(/\s+/) : [];
    const { offsets, ids, masks, tallies, text } = cols;
    const K = FACETS.length;
    const active = [];
    for (let k = 0; k < K; k++) { tallies[k].fill(0); if (cols.chosen[k]) active.push(k); }
    const admits = (k, i) => {
      const m = masks[k], v = ids[k];
      for (let j = offsets[k][i], end = offsets[k][i + 1]; j < end; j++) if (m[v[j]]) return true;
      return false;
    };
    const add = (k, i) => { const t = tallies[k], v = ids[k]; for (let j = offsets[k][i]; j < offsets[k][i + 1]; j++) t[v[j]]++; };
    const matches = [];
    const sorted = order(state.sort);
    for (let r = 0; r < sorted.length; r++) {
      const i = sorted[r];
      if (words.length) {
        const s = text[i];
        let all = true;
        for (const w of words) if (!s.includes(w)) { all = false; break; }
        if (!all) continue;
      }
      let missed = -1, misses = 0;
      for (const k of active) {
        if (admits(k, i)) continue;
        if (++misses > 1) break;
        missed = k;
      }
      if (misses === 0) {
        matches.push(state.assets[i]);
        for (let k = 0; k < K; k++) add(k, i);
      } else if (misses === 1) add(missed, i);
    }
    state.matches = matches;
    renderFacets();
    state.shown = 0;
    showCards(pageSize(), true);
    $("count").textContent = `${matches.length} of ${state.assets.length} assets`;
    state.timing.filter_ms = performance.now() - t0;
    return state.timing.filter_ms;
  }

  function buildFacets() {  // once: one label per facet value, its count filled in by renderFacets
    const nav = $("facets");
    state.facetCounts = [];
    FACETS.forEach(([key, title], k) => {
      const values = cols.values[k];
      const box = el("div", "facet");
      box.dataset.facet = key;
      box.append(el("h3", "", title));
      const labels = values.map((v, j) => {
        const label = el("label", j < SHOWN_VALUES ? "" : "extra");
        const pick = el("input");
        pick.type = "checkbox";
        pick.dataset.value = v;
        pick.addEventListener("change", () => toggleFacet(key, v, pick.checked));
        const count = el("span", "n", "");
        label.append(pick, el("span", "", key === "flags" ? v.replace(/_/g, " ") : v), count);
        box.append(label);
        return [label, count];
      });
      state.facetCounts.push(labels);
      if (values.length > SHOWN_VALUES) {
        const more = el("button", "more-values", `${values.length - SHOWN_VALUES} more`);
        more.addEventListener("click", () => { box.classList.add("expanded"); more.remove(); });
        box.append(more);
      }
      nav.append(box);
    });
  }

  function renderFacets() {  // the counts in place: only those that changed are written
    cols.tallies.forEach((tally, k) => {
      const shown = cols.shownTally[k];
      for (let j = 0; j < tally.length; j++) {
        const n = tally[j];
        if (n === shown[j]) continue;
        const [label, count] = state.facetCounts[k][j];
        count.textContent = String(n);
        if ((n === 0) !== (shown[j] === 0)) label.classList.toggle("zero", n === 0);
        shown[j] = n;
      }
    });
  }

  function toggleFacet(key, value, on) {
    const set = state.chosen[key] || (state.chosen[key] = new Set());
    if (on) set.add(value); else set.delete(value);
    const k = FACETS.findIndex(([name]) => name === key);
    const j = cols.values[k].indexOf(value);
    if (j >= 0) cols.masks[k][j] = on ? 1 : 0;
    cols.chosen[k] = cols.masks[k].reduce((s, x) => s + x, 0);
    const pick = state.facetCounts[k][j] && state.facetCounts[k][j][0].querySelector("input");
    if (pick && pick.checked !== on) pick.checked = on;
    return apply();
  }

  // ------------------------------------------------------------------ cards
  // Only the cards that fill the window are in the page; more are added as the list is scrolled. A card is
  // built once, as HTML in one batch with the other new ones, and kept for the next filter that shows it.
  function pageSize() {  // the cards that fill the window below the header (its last row in part)
    const width = Math.max(CARD_W, window.innerWidth - 250);
    const columns = Math.max(1, Math.floor((width + GAP) / (CARD_W + GAP)));
    const height = Math.max(CARD_H, state.cardHeight || 0);  // as tall as the first cards shown were
    const top = state.cardsTop || 0;
    return columns * Math.max(1, Math.ceil((window.innerHeight - top) / (height + GAP)));
  }

  function showCards(n, replace) {
    const next = state.matches.slice(state.shown, state.shown + n);
    const made = cards(next);
    const box = $("cards");
    if (replace) keep(box, made);
    else box.append(...made);
    state.shown += next.length;
    $("more").textContent = state.shown < state.matches.length ? `showing ${state.shown}; scroll for more` : "";
  }

  function keep(box, made) {  // `made` in the box in order, moving as few cards as it can: a card the browser
    // has laid out and that stays in the page is not laid out again from scratch
    const wanted = new Set(made);
    for (const c of [...box.children]) if (!wanted.has(c)) c.remove();
    let at = box.firstElementChild;
    for (const c of made) {
      if (c === at) at = at.nextElementSibling;
      else box.insertBefore(c, at);
    }
  }

  function showMore() {
    showCards(pageSize(), false);
  }

  const template = document.createElement("template");
  function cards(assets) {  // the card elements of `assets`, the missing ones made from one string of HTML
    const missing = assets.filter((a) => !state.cards.has(a.n));
    if (missing.length) {
      template.innerHTML = missing.map(cardHtml).join("");
      const made = [...template.content.children];
      missing.forEach((a, i) => { state.cards.set(a.n, made[i]); wire(a, made[i]); });
    }
    const picked = new Set(state.selected);
    return assets.map((a) => {
      const c = state.cards.get(a.n);
      const on = picked.has(a.id);
      if (c.classList.contains("selected") !== on) {
        c.classList.toggle("selected", on);
        c.querySelector(".pick").checked = on;
      }
      return c;
    });
  }

  const esc = (x) => String(x).replace(/[&<>"']/g, (ch) => `&#${ch.charCodeAt(0)};`);

  function table(head, rows) {  // rows of [text, class] cells, as HTML
    return `<table><tr>${head.map((h) => `<th>${esc(h)}</th>`).join("")}</tr>` +
      rows.map((cells) => `<tr>${cells.map(([text, cls]) => `<td class="${cls || ""}">${esc(text)}</td>`).join("")}</tr>`)
        .join("") + "</table>";
  }

  function cardHtml(a) {
    const alias = a.aliases.length ? ` <span class="alias">(${esc(a.aliases.join(", "))})</span>` : "";
    const flags = a.flags.length
      ? a.flags.map((f) => `<span class="flag" title="${esc(a.flag_notes.join("\n"))}">${esc(f.replace(/_/g, " "))}</span>`)
        .join("")
      : '<span class="clean">no quality flags</span>';
    const runs = a.runs && a.runs.length
      ? `<div class="runs">runs: ${a.runs.map((h) => `<a href="${esc(h)}">${esc(h.split("/").pop())}</a>`).join("")}</div>` : "";
    const preview = `<div class="preview"><canvas width="150" height="150"></canvas>` +
      `<input type="range" min="0" step="any" value="0"` +
      (a.preview ? ` max="${(a.preview.frames - 1) / a.preview.fps}"` : "") + ">" +
      `<span class="t">${a.preview ? "hover or click to play" : "no preview"}</span></div>`;
    const info = `<div class="info"><div class="id"><input type="checkbox" class="pick" title="select for the command">` +
      `<span>${esc(a.id)}</span></div><div class="label">${esc(a.label)}${alias}</div>` +
      `<div class="meta">${esc(a.dataset || "no dataset")} · ${esc(a.licence || "no licence")} · ${esc(a.source)} · ` +
      `${fmt(a.duration, 2)} s @ ${esc(a.fps)} fps</div>` +
      `<div><span class="badge st-${esc(a.status)}">${esc(a.status)}</span>` +
      (a.codes.length ? ` <span class="meta">${esc(a.codes.join(" "))}</span>` : "") + "</div>" +
      (a.reasons ? `<div class="reason" title="${esc(a.reasons)}">${esc(a.reasons)}</div>` : "") +
      (a.trackers.length ? trackerLines(a) : "") + `<div class="flags">${flags}</div>` + runs + "</div>";
    // the segment table spans the whole card: it is wider than the text column
    const comp = a.composition ? `<div class="comp">${compositionTable(a.composition)}</div>` : "";
    return `<article class="card" data-n="${a.n}" data-id="${esc(a.id)}">${preview}${info}${comp}</article>`;
  }

  function wire(a, c) {  // a new card's controls
    const pick = c.querySelector(".pick");
    pick.addEventListener("change", () => select(a, pick.checked));
    if (!a.preview) return;
    const canvas = c.querySelector("canvas"), scrub = c.querySelector(".preview input"), time = c.querySelector(".t");
    const view = { a, canvas, scrub, time, t: 0, playing: false, pinned: false, last: null };
    canvas.addEventListener("mouseenter", () => play(view, true));
    canvas.addEventListener("mouseleave", () => { if (!view.pinned) play(view, false); });
    canvas.addEventListener("click", () => { view.pinned = !view.playing || !view.pinned; play(view, view.pinned); });
    scrub.addEventListener("input", () => { view.t = Number(scrub.value); draw(view); });
    canvas.view = view;
    observer.observe(canvas);
  }

  function trackerLines(a) {  // one line per tracker (a table costs the page more layout than the card's rest)
    return '<div class="ev">' + a.trackers.map((t) => `<div><b>${esc(t.tracker)}</b> ` +
      `<span class="r-${esc(t.result)}">${t.result === "warn" ? "pass*" : esc(t.result)}</span> ` +
      `err <span title="mean">${fmt(t.mean)}</span> / <span title="peak">${fmt(t.peak)}</span> rad · ` +
      `exit ${t.exit === null ? "-" : `frame ${t.exit}`}</div>`).join("") + "</div>";
  }

  function compositionTable(comp) {
    return `<details><summary>composed (${esc(comp.method)}): ${comp.segments.length} segments, ` +
      `${comp.boundaries.length} boundaries</summary>` +
      table(["segment", "kind", "frames", "asset"], comp.segments.map((s) => [
        [s.name], [s.kind, "num"], [`${s.start}-${s.end}`, "num"], [s.asset || "-"]])) +
      table(["boundary", "decision", "d", "risk"], comp.boundaries.map((b) => [
        [`${b.from} → ${b.to}`], [b.decision, "num"], [fmt(b.d), "num"], [fmt(b.risk), "num"]])) + "</details>";
  }

  // ------------------------------------------------------------------ previews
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
    const W = canvas.width, H = canvas.height, s = H / 1.8;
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
    g.fillStyle = "rgba(40, 48, 60, 0.28)";  // each foot's shadow on the floor: a gap under it is height
    names.forEach((name, k) => {
      if (!name.endsWith("_ankle") && !name.endsWith("_toe")) return;
      const [x, y] = proj(p[3 * k], p[3 * k + 1], 0);
      g.beginPath();
      g.ellipse(x, y, 4, 2, 0, 0, 2 * Math.PI);
      g.fill();
    });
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
    const mark = (name) => { state.timing[name] = performance.now() - t0; };
    state.timing.script_ms = started;  // since navigation started: catalogue.js running
    state.timing.data_ms = t0;  // data.js read and parsed
    state.doc = doc;
    state.assets = doc.assets.map(prepare);
    state.assets.forEach((a) => state.byN.set(a.n, a));
    buildColumns();
    mark("columns_ms");
    $("library").textContent = doc.library;
    $("search").addEventListener("input", (e) => { state.search = e.target.value.trim().toLowerCase(); apply(); });
    $("sort").addEventListener("change", (e) => { state.sort = e.target.value; apply(); });
    $("command-kind").addEventListener("change", updateCommand);
    $("copy").addEventListener("click", copy);
    $("select-all").addEventListener("click", () => selectMany(state.matches, true));
    $("select-none").addEventListener("click", () => selectMany(state.assets, false));
    const more = new IntersectionObserver((items) => {
      if (!items.some((i) => i.isIntersecting) || state.shown >= state.matches.length) return;
      showMore();
      more.unobserve($("more"));  // observed afresh: still in view after these cards, it reports again
      more.observe($("more"));
    });
    more.observe($("more"));
    buildFacets();
    mark("facets_ms");
    apply();
    const first = $("cards").firstElementChild;
    if (first) {  // laid out once here, as the first paint would
      state.cardHeight = first.offsetHeight;
      state.cardsTop = $("cards").getBoundingClientRect().top;
    }
    mark("cards_ms");
    updateCommand();
    state.timing.render_ms = performance.now() - t0;
    state.timing.loaded_ms = performance.now();  // since navigation started: data.js parsed, first cards shown
  }

  return { load, preview, apply, state, command, toggleFacet, select, loadPreview };
})();
