// The live view's page (decosim run --live): one uPlot chart per output
// (the first 16), y over t, with its error against the exact solution in a
// small chart below, fed by the server's event stream (/events):
//   meta      what the run is: names, units, samples expected, t_end
//   reset     forget what was drawn (the server's history does not go on
//             from the id this page had)
//   (message) one kept sample: {"k","t","y":[...],"err":[...]} (null: none)
//   progress  {"phase","fraction","k","nsamples"}, about every 250 ms
//   end       the run is over ({"ok"}); /summary then has its figures
// The browser's EventSource reconnects by itself and sends the last id, so a
// page that lost its connection goes on where it was.  After `end` the page
// closes the stream, so that it does not reconnect to a finished run.
"use strict";

(function () {
  const BLUE = "rgb(31, 90, 180)"; // the run, as in decosim's figures
  const RED = "rgb(200, 40, 40)"; // its error against exact
  const FONT = '12px "DejaVu Sans", system-ui, sans-serif';

  const $ = (id) => document.getElementById(id);
  let meta = null, metaText = "";
  let ts = []; // sample times, shared by every chart
  let panels = [];
  let lastK = -1, ended = false, dirty = false;
  let es = null;

  function fmt(v, digits) {
    if (v === null || v === undefined || !isFinite(v)) return "-";
    // Trailing zeros of the mantissa go ("2.50000" -> "2.5"), never those of
    // an integer part ("100000").
    return Number(v).toPrecision(digits || 6).replace(/(\.\d*?)0+(e|$)/, "$1$2")
      .replace(/\.(e|$)/, "$1");
  }

  function status(text) { $("status").textContent = text; }

  function columns(n) { return n <= 1 ? 1 : n <= 4 ? 2 : n <= 9 ? 3 : 4; }

  // Chart sizes from the window: the grid fills the width, and its rows the
  // height left under the header when that leaves room for a readable chart.
  function sizes() {
    const n = Math.max(1, meta.shown), nc = columns(n), nr = Math.ceil(n / nc);
    const grid = $("grid");
    const width = Math.floor((grid.clientWidth - 32 - 10 * (nc - 1)) / nc) - 18;
    const top = grid.getBoundingClientRect().top + window.scrollY;
    const perRow = (window.innerHeight - top - 56 - 10 * (nr - 1)) / nr; // 56: the footer
    const errH = 120;
    const yH = Math.max(150, Math.min(320, Math.floor(perRow - errH - 64)));
    return { nc: nc, width: Math.max(200, width), yH: yH, errH: errH };
  }

  // Tick labels: an error of 1e-12 must not read "0", so small and large
  // ranges are written with an exponent.
  function ticks(u, splits) {
    const m = Math.max.apply(null, splits.map((v) => Math.abs(v)));
    return splits.map((v) => {
      if (v === 0) return "0";
      if (m < 1e-3 || m >= 1e6) return fmt(Number(v.toExponential(2)), 3);
      return fmt(v, 6);
    });
  }

  // y ticks at 1, 2, 2.5 or 5 times a power of ten, about 30 px apart and
  // at least three, at any scale (uPlot's own steps stop above an error of
  // 1e-12, where it drew a lone 0).
  function splits(u, axis, min, max) {
    const range = max - min;
    if (!(range > 0) || !isFinite(range)) return [min];
    const n = Math.max(2, Math.floor(u.bbox.height / devicePixelRatio / 30));
    // range / n lies in [e, 10 e): start from the smallest step above it.
    const e = Math.pow(10, Math.floor(Math.log10(range / n)));
    const steps = [10, 5, 2.5, 2, 1, 0.5].map((f) => f * e);
    let j = 0;
    while (steps[j + 1] >= range / n) j++;
    for (;; j++) {
      const out = [];
      for (let i = Math.ceil(min / steps[j]); i * steps[j] <= max + 1e-9 * steps[j]; i++)
        out.push(i * steps[j]);
      if (out.length >= 3 || j + 1 === steps.length) return out;
    }
  }

  function axes(tLabel, label) {
    const grid = { stroke: "#e4e7ec", width: 1 };
    const tick = { stroke: "#c4cad4", width: 1 };
    return [
      { stroke: "#1d2330", font: FONT, labelFont: FONT, grid: grid, ticks: tick, values: ticks,
        label: tLabel, labelSize: tLabel ? 18 : 0, size: 30 },
      { stroke: "#1d2330", font: FONT, labelFont: FONT, grid: grid, ticks: tick, values: ticks,
        label: label, labelSize: 18, size: 70, splits: splits },
    ];
  }

  // The x axis is labelled on the lowest chart of a panel only.
  function chart(el, width, height, tLabel, label, colour, data) {
    const tEnd = meta.t_end > 0 ? meta.t_end : 1;
    return new uPlot({
      width: width, height: height,
      legend: { show: false },
      cursor: { sync: { key: "decosim" }, drag: { x: false, y: false } },
      scales: { x: { time: false, range: () => [0, tEnd] } },
      axes: axes(tLabel, label),
      series: [{}, { stroke: colour, width: 2, points: { show: false } }],
    }, data, el);
  }

  function build(m) {
    meta = m;
    const grid = $("grid");
    panels.forEach((p) => { p.y.destroy(); if (p.err) p.err.destroy(); });
    grid.textContent = "";
    panels = [];
    ts = [];
    lastK = -1;
    $("run-title").textContent = m.title || "";
    $("note").textContent = m.note ? m.note + " (as in the figure)." : "";
    const s = sizes();
    grid.style.gridTemplateColumns = "repeat(" + s.nc + ", minmax(0, 1fr))";
    for (let i = 0; i < m.shown; i++) {
      const unit = m.units[i] || "";
      const sec = document.createElement("section");
      sec.className = "panel";
      const head = document.createElement("div");
      head.className = "panel-head";
      const name = document.createElement("span");
      name.className = "name";
      name.textContent = m.names[i] + (unit ? " [" + unit + "]" : "");
      const now = document.createElement("span");
      now.className = "now";
      head.append(name, now);
      const yEl = document.createElement("div");
      const errLabel = document.createElement("div");
      errLabel.className = "err-label";
      errLabel.textContent = "error against the exact solution" + (unit ? " [" + unit + "]" : "");
      const errEl = document.createElement("div");
      const foot = document.createElement("div");
      foot.className = "panel-foot";
      sec.append(head, yEl, errLabel, errEl, foot);
      grid.append(sec);
      const p = { ys: [], errs: [], now: now, foot: foot, errEl: errEl, errLabel: errLabel,
                  unit: unit, hasErr: null };
      p.yEl = yEl;
      p.y = chart(yEl, s.width, s.yH, "", unit || "y", BLUE, [ts, p.ys]);
      p.err = chart(errEl, s.width, s.errH, "t [s]", "error", RED, [ts, p.errs]);
      panels.push(p);
    }
  }

  // No exact reference: the error chart gives way to a note saying so.
  function noReference(p) {
    p.err.destroy();
    p.err = null;
    // The run's chart is now the lowest: it takes the t label.
    const s = sizes();
    p.y.destroy();
    p.y = chart(p.yEl, s.width, s.yH, "t [s]", p.unit || "y", BLUE, [ts, p.ys]);
    p.errEl.className = "noref";
    p.errEl.style.height = sizes().errH + "px";
    p.errEl.textContent = "no exact reference: no error to show";
    p.errLabel.textContent = "";
  }

  function clear() {
    ts.length = 0;
    panels.forEach((p) => { p.ys.length = 0; p.errs.length = 0; });
    lastK = -1;
    dirty = true;
  }

  function sample(d) {
    if (!meta || d.k <= lastK) return;
    lastK = d.k;
    ts.push(d.t);
    for (let i = 0; i < panels.length; i++) {
      const p = panels[i];
      p.ys.push(d.y[i]);
      p.errs.push(d.err[i]);
      if (p.hasErr === null) {
        p.hasErr = d.err[i] !== null;
        if (!p.hasErr) noReference(p);
      }
    }
    dirty = true;
  }

  // One redraw a frame, however many events came.
  function frame() {
    if (dirty && meta) {
      dirty = false;
      const n = ts.length;
      panels.forEach((p) => {
        p.y.setData([ts, p.ys]);
        if (p.err) p.err.setData([ts, p.errs]);
        if (n) p.now.textContent = fmt(p.ys[n - 1]) + (p.unit ? " " + p.unit : "") +
                                   " at t = " + fmt(ts[n - 1], 5) + " s";
      });
    }
    requestAnimationFrame(frame);
  }

  function progress(d) {
    if (ended) return;
    const bar = $("bar");
    const known = d.fraction !== null && d.fraction !== undefined;
    bar.classList.toggle("unknown", !known);
    $("fill").style.width = known ? (100 * d.fraction).toFixed(1) + "%" : "";
    let text = d.phase + (known ? " " + (100 * d.fraction).toFixed(0) + " %" : "");
    if (d.k !== null && d.nsamples) text += ", sample " + (d.k + 1) + " of " + d.nsamples;
    status(text);
  }

  function showSummary(s) {
    if (s.failed) {
      $("bar").classList.add("failed");
      status("the run failed: " + (s.error || "see decosim's messages"));
      return;
    }
    const parts = [s.method, "h = " + fmt(s.h) + " s", s.precision, s.backend];
    if (s.steps !== undefined) parts.push(s.steps + " steps");
    if (s.wall_s !== undefined) parts.push("wall time " + fmt(s.wall_s, 3) + " s");
    $("summary").textContent = (s.model ? s.model + ": " : "") +
                               parts.filter((x) => x !== undefined && x !== null).join(", ");
    const byName = {};
    (s.outputs || []).forEach((o) => { byName[o.name] = o; });
    panels.forEach((p, i) => {
      const o = byName[meta.names[i]];
      if (!o) return;
      const u = p.unit ? " " + p.unit : "";
      let text = "final " + fmt(o.final, 15) + u;
      if (o.exact_final !== null && o.exact_final !== undefined)
        text += ", exact " + fmt(o.exact_final, 15) + u;
      if (o.max_rel_error !== null && o.max_rel_error !== undefined)
        text += ", max rel error " + fmt(o.max_rel_error, 3);
      p.foot.textContent = text;
    });
  }

  // /summary answers 503 until decosim has written it (just after `end`).
  function fetchSummary(tries) {
    fetch("/summary", { cache: "no-store" }).then((r) => {
      if (r.status === 503 && tries > 0) {
        setTimeout(() => fetchSummary(tries - 1), 500);
        return null;
      }
      return r.ok ? r.json() : null;
    }).then((s) => { if (s) showSummary(s); }).catch(() => {});
  }

  function finish(d) {
    ended = true;
    es.close();
    const bar = $("bar");
    bar.classList.remove("unknown");
    if (d.ok) {
      $("fill").style.width = "100%";
      status("finished: " + ts.length + " of " + (meta ? meta.nsamples : "?") +
             " samples drawn");
    } else {
      bar.classList.add("failed");
      status("the run failed or was stopped");
    }
    fetchSummary(40);
  }

  function connect() {
    es = new EventSource("/events");
    es.addEventListener("meta", (e) => {
      // The same run again (a reconnect): keep what is drawn.
      if (e.data !== metaText) { metaText = e.data; build(JSON.parse(e.data)); }
    });
    es.addEventListener("reset", clear);
    es.addEventListener("progress", (e) => progress(JSON.parse(e.data)));
    es.addEventListener("end", (e) => finish(JSON.parse(e.data)));
    es.onmessage = (e) => sample(JSON.parse(e.data));
    es.onerror = () => { if (!ended) status("connection lost: reconnecting"); };
  }

  window.addEventListener("resize", () => {
    if (!meta) return;
    const s = sizes();
    panels.forEach((p) => {
      p.y.setSize({ width: s.width, height: s.yH });
      if (p.err) p.err.setSize({ width: s.width, height: s.errH });
    });
  });

  connect();
  requestAnimationFrame(frame);
})();
