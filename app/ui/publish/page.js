// mm-lab published run: the side panel (title, status, time, charts with a cursor, scenario).
// The replay's time is read from viser's player: its scrub bar is a Mantine slider whose thumb
// carries aria-valuenow = the playback time [s] (viser/client/src/FilePlayback.tsx). Clicking a
// chart seeks there through the player's time box; viser then pauses, as when it is scrubbed.
// Text from the data is only ever set with textContent (a scenario's notes are free-form).
(() => {
  "use strict";
  const data = JSON.parse(document.getElementById("mmlab-data").textContent);
  const side = document.getElementById("mmlab-side");
  const t = data.t;
  const t0 = t[0];
  const t1 = t[t.length - 1];

  function el(tag, parent, text, cls) {
    const node = document.createElement(tag);
    if (text !== undefined) node.textContent = text;
    if (cls) node.className = cls;
    if (parent) parent.appendChild(node);
    return node;
  }

  function table(parent, rows) {
    const tab = el("table", parent);
    for (const [key, value] of rows) {
      const tr = el("tr", tab);
      el("td", tr, key);
      el("td", tr, value);
    }
  }

  // -- header ------------------------------------------------------------------------------
  document.title = data.title;
  el("h1", side, data.title);
  el("div", side, data.status, "mmlab-status");
  const timeLine = el("div", side, "", "mmlab-time");
  timeLine.id = "mmlab-time";
  el("div", side, data.hint, "mmlab-hint");

  // -- charts ------------------------------------------------------------------------------
  const fmt = (v) => {
    if (v === null || v === undefined) return "–";
    const a = Math.abs(v);
    if (a !== 0 && (a < 1e-3 || a >= 1e5)) return v.toExponential(2);
    return v.toPrecision(3);
  };
  const asinh = (v) => Math.asinh(v);
  const tickLabel = (v) => {
    const a = Math.abs(v);
    return a !== 0 && (a < 1e-3 || a >= 1e5) ? v.toExponential(0) : String(+v.toPrecision(6));
  };

  function niceTicks(lo, hi, n) {
    const span = hi - lo;
    if (!(span > 0)) return [lo];
    const raw = span / n;
    const mag = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 5, 10].map((k) => k * mag).find((s) => span / s <= n) || 10 * mag;
    const out = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-9 * span; v += step) out.push(Math.abs(v) < 1e-12 * span ? 0 : v);
    return out;
  }

  function yRange(chart) {
    if (chart.range) return chart.range;
    let lo = Infinity;
    let hi = -Infinity;
    for (const s of chart.series) for (const v of s.y) if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    if (!isFinite(lo)) return [-1, 1];
    if (hi - lo < 1e-12) { lo -= 0.5 + Math.abs(lo) * 0.1; hi += 0.5 + Math.abs(hi) * 0.1; }
    const pad = 0.06 * (hi - lo);
    return [lo - pad, hi + pad];
  }

  const PAD = { left: 52, right: 8, top: 6, bottom: 20 };
  const charts = data.charts.map((chart) => {
    const box = el("div", side, undefined, "mmlab-chart");
    el("div", box, chart.title, "mmlab-title");
    const canvas = el("canvas", box);
    canvas.style.height = Math.round(130 * chart.height) + "px";
    const legend = el("div", box, undefined, "mmlab-legend");
    const values = chart.series.map((s) => {
      const item = el("span", legend);
      const sw = el("span", item, undefined, "swatch");
      sw.style.borderTopColor = s.color;
      if (s.dash.length) sw.style.borderTopStyle = s.dash[0] < 3 ? "dotted" : "dashed";
      el("span", item, s.label + " = ");
      return el("span", item, "");
    });
    const f = chart.asinh ? asinh : (v) => v;
    const [ylo, yhi] = yRange(chart);
    return { chart, canvas, values, f, ylo: f(ylo), yhi: f(yhi), bg: null, w: 0, h: 0 };
  });

  function drawBackground(c) {
    const dpr = window.devicePixelRatio || 1;
    const w = c.canvas.clientWidth;
    const h = c.canvas.clientHeight;
    if (w === 0 || h === 0) return false;
    c.w = w;
    c.h = h;
    const bg = document.createElement("canvas");
    bg.width = Math.round(w * dpr);
    bg.height = Math.round(h * dpr);
    const g = bg.getContext("2d");
    g.scale(dpr, dpr);
    const X = (v) => PAD.left + ((v - t0) / (t1 - t0 || 1)) * (w - PAD.left - PAD.right);
    const Y = (v) => PAD.top + (1 - (c.f(v) - c.ylo) / (c.yhi - c.ylo)) * (h - PAD.top - PAD.bottom);
    c.X = X;
    g.font = "10.5px sans-serif";
    g.fillStyle = "#555";
    g.strokeStyle = "#e6e6e6";
    g.lineWidth = 1;
    const yticks = c.chart.ticks.length ? c.chart.ticks : niceTicks(c.ylo, c.yhi, Math.max(3, Math.floor(h / 28)));
    g.textAlign = "right";
    g.textBaseline = "middle";
    for (const v of yticks) {
      const y = Y(v);
      g.beginPath(); g.moveTo(PAD.left, y); g.lineTo(w - PAD.right, y); g.stroke();
      g.fillText(tickLabel(v), PAD.left - 4, y);
    }
    g.textAlign = "center";
    g.textBaseline = "top";
    for (const v of niceTicks(t0, t1, Math.max(2, Math.floor(w / 70)))) {
      const x = X(v);
      g.beginPath(); g.moveTo(x, PAD.top); g.lineTo(x, h - PAD.bottom); g.stroke();
      g.fillText(String(+v.toFixed(3)), x, h - PAD.bottom + 3);
    }
    g.save();
    g.beginPath();
    g.rect(PAD.left, PAD.top, w - PAD.left - PAD.right, h - PAD.top - PAD.bottom);
    g.clip();
    for (const s of c.chart.series) {
      g.strokeStyle = s.color;
      g.lineWidth = 1.5;
      g.setLineDash(s.dash);
      g.beginPath();
      let pen = false;
      for (let i = 0; i < t.length; i++) {
        if (s.y[i] === null) { pen = false; continue; }
        const x = X(t[i]);
        const y = Y(s.y[i]);
        if (pen) g.lineTo(x, y); else g.moveTo(x, y);
        pen = true;
      }
      g.stroke();
    }
    g.restore();
    g.setLineDash([]);
    g.strokeStyle = "#999";
    g.strokeRect(PAD.left + 0.5, PAD.top + 0.5, w - PAD.left - PAD.right - 1, h - PAD.top - PAD.bottom - 1);
    g.textAlign = "left";
    g.fillText("t [s]", 2, h - PAD.bottom + 3);
    c.canvas.width = bg.width;
    c.canvas.height = bg.height;
    c.bg = bg;
    return true;
  }

  function index(time) {
    let lo = 0;
    let hi = t.length - 1;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (t[mid] <= time + 1e-9) lo = mid; else hi = mid - 1;
    }
    return lo;
  }

  function drawCursor(c, time, i) {
    if ((!c.bg || c.w !== c.canvas.clientWidth || c.h !== c.canvas.clientHeight) && !drawBackground(c)) return;
    const g = c.canvas.getContext("2d");
    const dpr = c.bg.width / c.w;
    g.setTransform(1, 0, 0, 1, 0, 0);
    g.clearRect(0, 0, c.canvas.width, c.canvas.height);
    g.drawImage(c.bg, 0, 0);
    g.scale(dpr, dpr);
    const x = c.X(time);
    g.strokeStyle = "#111";
    g.lineWidth = 1.2;
    g.beginPath(); g.moveTo(x, PAD.top); g.lineTo(x, c.h - PAD.bottom); g.stroke();
    c.chart.series.forEach((s, k) => { c.values[k].textContent = fmt(s.y[i]); });
  }

  // -- the replay's clock, and seeking it --------------------------------------------------
  function slider() {
    return document.querySelector("[role=slider][aria-valuemax]");
  }

  function replayTime() {
    const thumb = slider();
    const v = thumb ? parseFloat(thumb.getAttribute("aria-valuenow")) : 0;
    return Math.min(t1, t0 + (isFinite(v) ? v : 0));
  }

  // Seeking types the time into the player's time box, as a user would: its onChange jumps there
  // exactly and pauses (the scrub bar could only be pressed to the nearest pixel). The box keeps
  // the focus it takes (a blur would re-commit its 0.1 s display); `ours` marks that focus as ours.
  let ours = null;
  function timeBox() {
    return document.querySelector("input.mantine-NumberInput-input");
  }
  function seek(time) {
    const box = timeBox();
    if (!box) return;
    if (document.activeElement !== box) ours = box;
    const setValue = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, "value").set;
    const value = Math.min(t1 - t0, Math.max(0, time - t0));
    const text = String(+value.toFixed(6)); // "4.5" when the box shows "4.5" would be no change: "4.500000"
    setValue.call(box, text === box.value ? value.toFixed(6) : text);
    box.dispatchEvent(new Event("input", { bubbles: true }));
  }
  document.addEventListener("pointerdown", (ev) => { if (ev.target === ours) ours = null; }, true);

  for (const c of charts) {
    c.canvas.addEventListener("click", (ev) => {
      if (!c.X) return;
      const r = c.canvas.getBoundingClientRect();
      const frac = (ev.clientX - r.left - PAD.left) / (r.width - PAD.left - PAD.right);
      seek(t0 + Math.min(1, Math.max(0, frac)) * (t1 - t0));
    });
  }
  // , and . step one row, as in video players (viser's camera takes the arrow keys).
  window.addEventListener(
    "keydown",
    (ev) => {
      if (ev.key !== "," && ev.key !== ".") return;
      const target = ev.target;
      const typing = target && /^(INPUT|TEXTAREA|SELECT)$/.test(target.tagName) && target !== ours;
      if (typing || ev.ctrlKey || ev.metaKey || ev.altKey) return;
      ev.preventDefault();
      ev.stopPropagation();
      const now = replayTime();
      const i = index(now);
      const back = t[i] < now - 1e-6 ? i : i - 1; // from between two rows, "," goes to the row before
      seek(t[Math.min(t.length - 1, Math.max(0, ev.key === "." ? i + 1 : back))]);
    },
    true,
  );

  // -- details below the charts ------------------------------------------------------------
  el("h2", side, "Scenario");
  table(side, data.scenario);
  el("h2", side, "Summary of the run");
  table(side, data.summary);
  el("h2", side, "Run it again");
  el("code", el("pre", side), data.reproduce);
  const details = el("details", side);
  el("summary", details, "The scenario as stored in the CSV");
  el("pre", details, data.scenario_json);

  // -- the loop: redraw when the time or the layout changed ----------------------------------
  let shown = null;
  let width = 0;
  function frame() {
    const time = replayTime();
    if (time !== shown || side.clientWidth !== width) {
      shown = time;
      width = side.clientWidth;
      const i = index(time);
      timeLine.textContent = "t = " + time.toFixed(2) + " s";
      timeLine.dataset.t = String(time);
      for (const c of charts) drawCursor(c, time, i);
    }
    requestAnimationFrame(frame);
  }
  requestAnimationFrame(frame);
})();
