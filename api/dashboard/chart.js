// hushtune dashboard: a small SVG chart renderer for the study page's own charts (convergence,
// cost decomposition, gain importances), so the first chart is drawn as soon as its data arrives
// instead of after plotly.js (4.8 MB) has been compiled, which takes seconds on a slow machine.
// Plotly is still used for the heavy charts (parallel coordinates, 3-D, maps), loaded on demand.
//
// Each chart keeps what it drew on its element, in plotly's shape, so tests and benchmarks read
// one model for both kinds of chart: el.data = [{name, type, x, y}], el.layout = {title, xaxis, yaxis}.
// Scatter charts zoom by dragging a box (double-click or "reset zoom" to go back); hovering shows
// the nearest point; a click on a point calls onClick(traceIndex, pointIndex).
const NS = "http://www.w3.org/2000/svg";
const esc = (s) => String(s).replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" })[c]);
const num = (v) => (Math.abs(v) >= 1e5 || (v !== 0 && Math.abs(v) < 1e-3) ? v.toExponential(1) : String(+v.toPrecision(4)));

// Ticks at 1, 2 and 5 of each decade spanning [lo, hi], about `want` of them.
export function niceTicks(lo, hi, want = 6) {
  if (!(hi > lo)) return [lo];
  const raw = (hi - lo) / want, mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= raw) || 10 * mag;
  const out = [];
  for (let t = Math.ceil(lo / step) * step; t <= hi + step * 1e-9; t += step) out.push(+t.toPrecision(12));
  return out;
}

function frame(el, title, legend) {
  el.classList.add("svg-chart");
  el.replaceChildren();
  el.classList.remove("empty");
  const head = document.createElement("div");
  head.className = "chart-title gtitle";
  head.textContent = title;
  const leg = document.createElement("div");
  leg.className = "chart-legend";
  for (const { name, color, symbol } of legend) {
    const item = document.createElement("span");
    item.innerHTML = `<svg width="18" height="10" aria-hidden="true">${symbolPath(symbol, 9, 5, 7, color)}</svg>`;
    item.append(document.createTextNode(name));
    leg.append(item);
  }
  const svg = document.createElementNS(NS, "svg");
  const tip = document.createElement("div");
  tip.className = "chart-tip"; tip.hidden = true;
  el.append(head, leg, svg, tip);
  const width = Math.max(200, el.clientWidth);
  const height = Math.max(220, (el.clientHeight || 380) - head.offsetHeight - leg.offsetHeight - 8);
  svg.setAttribute("width", width); svg.setAttribute("height", height);
  svg.setAttribute("viewBox", `0 0 ${width} ${height}`);
  return { svg, tip, width, height };
}

function symbolPath(symbol, x, y, s, color) {
  const h = s / 2;
  if (symbol === "x") return `<path d="M${x - h} ${y - h}L${x + h} ${y + h}M${x - h} ${y + h}L${x + h} ${y - h}" stroke="${color}" stroke-width="2"/>`;
  if (symbol === "diamond") return `<path d="M${x} ${y - h - 1}L${x + h + 1} ${y}L${x} ${y + h + 1}L${x - h - 1} ${y}Z" fill="${color}"/>`;
  if (symbol === "line") return `<path d="M${x - 8} ${y}H${x + 8}" stroke="${color}" stroke-width="2.5"/>`;
  if (symbol === "bar") return `<rect x="${x - 6}" y="${y - 4}" width="12" height="8" fill="${color}"/>`;
  return `<circle cx="${x}" cy="${y}" r="${h / 1.4}" fill="${color}"/>`;
}

// ---------------------------------------------------------------- x-y chart (scatter, steps)
// spec: {title, xTitle, yAxis: {type: "log"|"linear", range, tickvals?, ticktext?, title},
//        xRange: [lo, hi], traces: [{name, x, y, mode: "markers"|"steps", color, size, symbol,
//        hover(i) -> text, legend?}], onClick(traceIndex, i)}.
export function xyChart(el, spec) {
  el._spec = spec;
  el._view = null;
  drawXY(el);
  redrawOnResize(el, drawXY);
}

// A chart takes the width it has: drawn again when its box changes width (a view shown, a rotation).
function redrawOnResize(el, draw) {
  if (el._resize) { el._resize.draw = draw; return; }
  el._resize = { draw, width: el.clientWidth };
  new ResizeObserver(() => {
    if (el.clientWidth && el.clientWidth !== el._resize.width) { el._resize.width = el.clientWidth; el._resize.draw(el); }
  }).observe(el);
}

function drawXY(el) {
  const spec = el._spec;
  if (!spec) return;
  const log = spec.yAxis.type === "log";
  const legend = spec.traces.filter((t) => t.legend !== false).map((t) => ({ name: t.name, color: t.color, symbol: t.mode === "steps" ? "line" : t.symbol }));
  const { svg, tip, width, height } = frame(el, spec.title, legend);
  const narrow = width < 500;
  const m = { l: narrow ? 52 : 64, r: 12, t: 8, b: 44 };
  const pw = width - m.l - m.r, ph = height - m.t - m.b;
  const full = { x: spec.xRange, y: spec.yAxis.range };
  const view = el._view || full;
  const fy = (v) => (log ? Math.log10(v) : v);
  const sx = (v) => m.l + ((v - view.x[0]) / (view.x[1] - view.x[0] || 1)) * pw;
  const sy = (v) => m.t + ph - ((fy(v) - view.y[0]) / (view.y[1] - view.y[0] || 1)) * ph;
  let yt = spec.yAxis.tickvals, ytext = spec.yAxis.ticktext;
  if (!yt || el._view) {
    if (log) {
      const lo = Math.floor(view.y[0]), hi = Math.ceil(view.y[1]);
      yt = [];
      for (let e = lo; e <= hi; e++) for (const k of [1, 2, 5]) { const t = k * 10 ** e; if (Math.log10(t) >= view.y[0] && Math.log10(t) <= view.y[1]) yt.push(t); }
      if (yt.length < 3) yt = niceTicks(10 ** view.y[0], 10 ** view.y[1], 4);
    } else yt = niceTicks(view.y[0], view.y[1], 6);
    ytext = yt.map(num);
  }
  const xt = niceTicks(view.x[0], view.x[1], narrow ? 4 : 7);
  const parts = [`<defs><clipPath id="${el.id}-clip"><rect x="${m.l}" y="${m.t}" width="${pw}" height="${ph}"/></clipPath></defs>`];
  parts.push(`<rect x="${m.l}" y="${m.t}" width="${pw}" height="${ph}" fill="#fff" stroke="#d5dae2"/>`);
  yt.forEach((t, i) => {
    const y = sy(t);
    if (y < m.t - 0.5 || y > m.t + ph + 0.5) return;
    parts.push(`<g class="ytick"><line x1="${m.l}" x2="${m.l + pw}" y1="${y}" y2="${y}" stroke="#eef0f4"/><text x="${m.l - 6}" y="${y + 4}" text-anchor="end">${esc(ytext[i])}</text></g>`);
  });
  for (const t of xt) {
    const x = sx(t);
    parts.push(`<g class="xtick"><line x1="${x}" x2="${x}" y1="${m.t}" y2="${m.t + ph}" stroke="#eef0f4"/><text x="${x}" y="${m.t + ph + 16}" text-anchor="middle">${esc(num(t))}</text></g>`);
  }
  parts.push(`<text class="axis-title" x="${m.l + pw / 2}" y="${height - 6}" text-anchor="middle">${esc(spec.xTitle)}</text>`);
  parts.push(`<text class="axis-title" transform="translate(12 ${m.t + ph / 2}) rotate(-90)" text-anchor="middle">${esc(spec.yAxis.title)}</text>`);
  // Every point in one path per trace (a dot is a zero-length segment with a round cap), so 4,000
  // points are one element, not 4,000.
  const pts = [];
  spec.traces.forEach((t, ti) => {
    let d = "";
    const xs = [], ys = [];
    for (let i = 0; i < t.x.length; i++) {
      const X = sx(t.x[i]), Y = sy(t.y[i]);
      xs.push(X); ys.push(Y);
      if (t.mode === "steps") d += (i ? `H${X.toFixed(1)}V${Y.toFixed(1)}` : `M${X.toFixed(1)} ${Y.toFixed(1)}`);
      else if (t.symbol === "x") { const h = (t.size || 6) / 2; d += `M${(X - h).toFixed(1)} ${(Y - h).toFixed(1)}l${2 * h} ${2 * h}m0 ${-2 * h}l${-2 * h} ${2 * h}`; }
      else if (t.symbol === "diamond") { const h = (t.size || 10) / 2; d += `M${X.toFixed(1)} ${(Y - h).toFixed(1)}l${h} ${h}l${-h} ${h}l${-h} ${-h}Z`; }
      else d += `M${X.toFixed(1)} ${Y.toFixed(1)}h0`;
    }
    if (t.mode === "steps" && t.x.length) d += `H${sx(t.extendTo ?? t.x[t.x.length - 1]).toFixed(1)}`;
    const style = t.mode === "steps" ? `fill="none" stroke="${t.color}" stroke-width="2.5"`
      : t.symbol === "x" ? `fill="none" stroke="${t.color}" stroke-width="1.8"`
        : t.symbol === "diamond" ? `fill="${t.color}"` : `fill="none" stroke="${t.color}" stroke-width="${t.size || 4}" stroke-linecap="round"`;
    parts.push(`<path class="trace" data-trace="${ti}" clip-path="url(#${el.id}-clip)" d="${d}" ${style}/>`);
    if (t.mode === "steps") {
      let dots = "";
      for (let i = 0; i < xs.length; i++) dots += `M${xs[i].toFixed(1)} ${ys[i].toFixed(1)}h0`;
      parts.push(`<path clip-path="url(#${el.id}-clip)" d="${dots}" fill="none" stroke="${t.color}" stroke-width="6" stroke-linecap="round"/>`);
    }
    pts.push({ xs, ys });
  });
  parts.push(`<rect class="zoombox" hidden fill="rgba(59,125,221,0.15)" stroke="#3b7ddd"/>`);
  parts.push(`<rect class="hit" x="${m.l}" y="${m.t}" width="${pw}" height="${ph}" fill="transparent" style="cursor:crosshair"/>`);
  svg.innerHTML = parts.join("");
  if (el._view) {
    const b = document.createElement("button");
    b.className = "chart-reset"; b.textContent = "reset zoom"; b.type = "button";
    b.addEventListener("click", () => { el._view = null; drawXY(el); });
    el.append(b);
  }
  el.data = spec.traces.map((t) => ({ name: t.name, type: "scatter", mode: t.mode, x: t.x, y: t.y, customdata: t.customdata }));
  el.layout = {
    title: { text: spec.title }, xaxis: { title: { text: spec.xTitle }, range: view.x.slice() },
    yaxis: Object.assign({}, spec.yAxis, { title: { text: spec.yAxis.title }, range: view.y.slice() }),
  };

  const nearest = (px, py) => {
    let best = null, bd = 144;  // within 12 px
    pts.forEach(({ xs, ys }, ti) => {
      if (spec.traces[ti].hover === undefined) return;
      for (let i = 0; i < xs.length; i++) {
        const d = (xs[i] - px) ** 2 + (ys[i] - py) ** 2;
        if (d < bd) { bd = d; best = [ti, i]; }
      }
    });
    return best;
  };
  const hit = svg.querySelector(".hit"), box = svg.querySelector(".zoombox");
  const local = (e) => { const r = svg.getBoundingClientRect(); return [e.clientX - r.left, e.clientY - r.top]; };
  let drag = null;
  hit.addEventListener("pointerdown", (e) => { if (e.pointerType === "mouse" && e.button === 0) { drag = local(e); hit.setPointerCapture(e.pointerId); } });
  hit.addEventListener("pointermove", (e) => {
    const [px, py] = local(e);
    if (drag) {
      box.hidden = false;
      box.setAttribute("x", Math.min(drag[0], px)); box.setAttribute("y", Math.min(drag[1], py));
      box.setAttribute("width", Math.abs(px - drag[0])); box.setAttribute("height", Math.abs(py - drag[1]));
      tip.hidden = true;
      return;
    }
    const p = nearest(px, py);
    hit.style.cursor = p ? "pointer" : "crosshair";
    if (!p) { tip.hidden = true; return; }
    tip.textContent = spec.traces[p[0]].hover(p[1]);
    tip.hidden = false;
    const { xs, ys } = pts[p[0]];
    tip.style.left = Math.min(width - tip.offsetWidth - 4, xs[p[1]] + 10) + "px";
    tip.style.top = (svg.offsetTop + ys[p[1]] - 28) + "px";
  });
  hit.addEventListener("pointerleave", () => { tip.hidden = true; });
  hit.addEventListener("pointerup", (e) => {
    const [px, py] = local(e), start = drag;
    drag = null; box.hidden = true;
    if (start && Math.abs(px - start[0]) > 6 && Math.abs(py - start[1]) > 6) {
      const ix = (X) => view.x[0] + ((X - m.l) / pw) * (view.x[1] - view.x[0]);
      const iy = (Y) => view.y[0] + ((m.t + ph - Y) / ph) * (view.y[1] - view.y[0]);
      el._view = { x: [ix(Math.min(px, start[0])), ix(Math.max(px, start[0]))], y: [iy(Math.max(py, start[1])), iy(Math.min(py, start[1]))] };
      drawXY(el);
      return;
    }
    const p = nearest(px, py);
    if (p && spec.onClick) spec.onClick(p[0], p[1]);
  });
  hit.addEventListener("dblclick", () => { if (el._view) { el._view = null; drawXY(el); } });
  el.pick = (ti, i) => spec.onClick && spec.onClick(ti, i);  // what a click on that point does (tests)
}

// ---------------------------------------------------------------- horizontal bars
// spec: {title, xTitle, labels: [...], series: [{name, values, color}], format(v) -> text, labelTitle(i)?}.
export function barChart(el, spec) {
  el._barSpec = spec;
  drawBars(el);
  redrawOnResize(el, drawBars);
}

function drawBars(el) {
  const spec = el._barSpec;
  if (!spec) return;
  const { svg, tip, width } = frame(el, spec.title, spec.series.length > 1 ? spec.series.map((s) => ({ name: s.name, color: s.color, symbol: "bar" })) : []);
  const n = spec.labels.length, k = spec.series.length;
  const narrow = width < 500, rowH = k > 1 ? 26 : 20;
  const longest = Math.max(...spec.labels.map((l) => l.length));
  const m = { l: Math.min(narrow ? 150 : 190, 12 + 6.6 * longest), r: 56, t: 6, b: 40 };
  const ph = n * rowH, height = ph + m.t + m.b, pw = width - m.l - m.r;
  svg.setAttribute("height", height); svg.setAttribute("viewBox", `0 0 ${width} ${height}`);
  el.style.minHeight = "0";
  const max = Math.max(1e-12, ...spec.series.flatMap((s) => s.values.filter((v) => Number.isFinite(v))));
  const xt = niceTicks(0, max, narrow ? 3 : 5);
  const hi = Math.max(max, xt[xt.length - 1]);
  const sx = (v) => m.l + (Math.max(0, v) / hi) * pw;
  const parts = [];
  for (const t of xt) parts.push(`<g class="xtick"><line x1="${sx(t)}" x2="${sx(t)}" y1="${m.t}" y2="${m.t + ph}" stroke="#eef0f4"/><text x="${sx(t)}" y="${m.t + ph + 15}" text-anchor="middle">${esc(num(t))}</text></g>`);
  const bh = (rowH - 6) / k;
  spec.labels.forEach((label, i) => {
    const y0 = m.t + i * rowH + 3;
    const full = spec.labelTitle ? spec.labelTitle(i) : label;
    parts.push(`<text class="bar-label" x="${m.l - 6}" y="${y0 + (rowH - 6) / 2 + 4}" text-anchor="end"><title>${esc(full)}</title>${esc(label)}</text>`);
    spec.series.forEach((s, j) => {
      const v = s.values[i], w = Number.isFinite(v) ? sx(v) - m.l : 0;
      parts.push(`<rect class="hbar" data-i="${i}" data-s="${j}" x="${m.l}" y="${y0 + j * bh}" width="${Math.max(0, w)}" height="${bh - 1}" fill="${s.color}"/>`);
      if (k === 1 || narrow === false) parts.push(`<text class="bar-value" x="${m.l + Math.max(0, w) + 4}" y="${y0 + j * bh + bh / 2 + 3}">${esc(spec.format(v))}</text>`);
    });
  });
  parts.push(`<line x1="${m.l}" x2="${m.l}" y1="${m.t}" y2="${m.t + ph}" stroke="#9aa5b8"/>`);
  // Centred under the whole chart, not the bars: a long title still fits a 420 px screen.
  parts.push(`<text class="axis-title" x="${width / 2}" y="${height - 6}" text-anchor="middle">${esc(spec.xTitle)}</text>`);
  svg.innerHTML = parts.join("");
  svg.addEventListener("pointermove", (e) => {
    const r = e.target.closest && e.target.closest("rect.hbar");
    if (!r) { tip.hidden = true; return; }
    const i = +r.dataset.i, s = spec.series[+r.dataset.s];
    tip.textContent = `${spec.labelTitle ? spec.labelTitle(i) : spec.labels[i]} · ${s.name}: ${spec.format(s.values[i])}`;
    tip.hidden = false;
    tip.style.left = Math.min(width - tip.offsetWidth - 4, +r.getAttribute("width") + m.l + 8) + "px";
    tip.style.top = (svg.offsetTop + +r.getAttribute("y") - 24) + "px";
  });
  svg.addEventListener("pointerleave", () => { tip.hidden = true; });
  el.data = spec.series.map((s) => ({ name: s.name, type: "bar", orientation: "h", x: s.values, y: spec.labels }));
  el.layout = { title: { text: spec.title }, xaxis: { title: { text: spec.xTitle } } };
}
