// crossid's interactive figures: each <figure class="plot"> of the page is drawn with uPlot from
// the JSON in #crossid-figures (written by lib/report/page.cc). A series travels as min/max
// envelopes at a few resolutions, coarsest first; for the x range on screen each panel draws the
// coarsest level that gives at least a point per pixel. Panels of a figure, and figures with the
// same link (the time axes of one flight), share zoom, pan and cursor.
// window.crossidReport tells a test what was drawn: {ready, figures: [{id, panels, points}], errors}.
(function () {
  "use strict";
  const COLORS = ["#1f77b4", "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#7f7f7f", "#9467bd"];
  const status = { ready: false, figures: [], errors: [] };
  window.crossidReport = status;
  const groups = new Map(); // link -> [plot]
  let syncing = false;

  function decode(b64, wide) {
    const bin = atob(b64);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return wide ? new Float64Array(bytes.buffer) : new Float32Array(bytes.buffer);
  }

  function lowerBound(a, v) {
    let lo = 0;
    let hi = a.length;
    while (lo < hi) {
      const m = (lo + hi) >> 1;
      if (a[m] < v) lo = m + 1;
      else hi = m;
    }
    return lo;
  }

  function format(v) {
    if (v == null || !Number.isFinite(v)) return "-";
    const a = Math.abs(v);
    if (a !== 0 && (a < 1e-3 || a >= 1e5)) return v.toExponential(3);
    return Number(v.toPrecision(5)).toString();
  }

  // The level of `table` to draw for [min, max] on `px` pixels.
  function pick(table, min, max, px) {
    for (const lv of table.levels) {
      const a = lowerBound(lv.x, min);
      const b = lowerBound(lv.x, max);
      if (b - a >= px) return lv;
    }
    return table.levels[table.levels.length - 1];
  }

  // Columns `cols` of one level within [min, max] (and a point beyond each side), as uPlot's
  // aligned data: non-finite values (and values a log axis cannot draw) become gaps.
  function slice(lv, cols, min, max, logx, logy) {
    const x = lv.x;
    const a = Math.max(0, lowerBound(x, min) - 1);
    const b = Math.min(x.length, lowerBound(x, max) + 1);
    const xs = [];
    const keep = [];
    for (let i = a; i < b; i++) {
      if (Number.isFinite(x[i]) && (!logx || x[i] > 0)) {
        xs.push(x[i]);
        keep.push(i);
      }
    }
    const out = [xs];
    for (const c of cols) {
      const y = lv.y[c];
      const s = new Array(keep.length);
      for (let k = 0; k < keep.length; k++) {
        const v = y[keep[k]];
        // A logarithmic y axis is drawn as a linear one of log10 y, as x (uPlot's own log axes
        // lose themselves in ticks over tens of decades).
        s[k] = Number.isFinite(v) && (!logy || v > 0) ? (logy ? Math.log10(v) : v) : null;
      }
      out.push(s);
    }
    return out;
  }

  function extent(fig) {
    let lo = Infinity;
    let hi = -Infinity;
    for (const t of fig.tables) {
      const x = t.levels[0].x;
      for (let i = 0; i < x.length; i++) {
        if (Number.isFinite(x[i]) && (!fig.logx || x[i] > 0)) {
          lo = Math.min(lo, x[i]);
          hi = Math.max(hi, x[i]);
        }
      }
    }
    if (!(hi > lo)) {
      lo = Number.isFinite(lo) ? lo - 1 : 0;
      hi = Number.isFinite(hi) ? hi + 1 : 1;
    }
    return [lo, hi];
  }

  // The data of one panel for [min, max]: its series' columns from the tables they live in, joined
  // on x when there are several.
  function panelData(fig, panel, min, max, px) {
    const parts = [];
    for (const [t, cols] of panel.cols) {
      const lv = pick(fig.tables[t], min, max, px);
      parts.push(slice(lv, cols, min, max, fig.logx, panel.logy));
    }
    if (parts.length === 1) return parts[0];
    return uPlot.join(parts);
  }

  function countPoints(data) {
    let n = 0;
    for (let s = 1; s < data.length; s++) for (const v of data[s]) if (v != null) n++;
    return n;
  }

  function setRange(u, min, max) {
    const group = u.crossid.group;
    syncing = true;
    try {
      for (const p of group) relevel(p, min, max);
    } finally {
      syncing = false;
    }
  }

  function relevel(u, min, max) {
    const c = u.crossid;
    const data = panelData(c.fig, c.panel, min, max, Math.max(200, u.bbox.width / devicePixelRatio));
    u.batch(() => {
      u.setData(data, false);
      u.setScale("x", { min, max });
    });
  }

  function drawSpans(u) {
    const c = u.crossid;
    const ctx = u.ctx;
    const { left, top, width, height } = u.bbox;
    ctx.save();
    for (const [lo, hi, kind] of c.fig.spans) {
      let x0 = u.valToPos(lo, "x", true);
      let x1 = u.valToPos(hi, "x", true);
      x0 = Math.max(left, Math.min(left + width, x0));
      x1 = Math.max(left, Math.min(left + width, x1));
      if (x1 - x0 < 0.5) continue;
      ctx.fillStyle = kind === 1 ? "rgba(31,119,180,0.10)" : "rgba(0,0,0,0.10)";
      ctx.fillRect(x0, top, x1 - x0, height);
    }
    ctx.restore();
  }

  function drawLines(u) {
    const c = u.crossid;
    if (!c.panel.hlines.length) return;
    const ctx = u.ctx;
    const { left, top, width, height } = u.bbox;
    ctx.save();
    ctx.strokeStyle = "#d62728";
    ctx.setLineDash([6, 4]);
    ctx.lineWidth = 1.2 * devicePixelRatio;
    for (const v of c.panel.hlines) {
      if (c.panel.logy && !(v > 0)) continue;
      const y = u.valToPos(c.panel.logy ? Math.log10(v) : v, "y", true);
      if (!(y >= top && y <= top + height)) continue;
      ctx.beginPath();
      ctx.moveTo(left, y);
      ctx.lineTo(left + width, y);
      ctx.stroke();
    }
    ctx.restore();
  }

  // Shift+drag pans, Ctrl+wheel zooms about the cursor, double-click shows everything.
  function navigation(u) {
    const c = u.crossid;
    const over = u.over;
    const toVal = (px) => u.posToVal(px, "x");
    u.root.addEventListener(
      "mousedown",
      (e) => {
        if (!e.shiftKey || e.button !== 0) return;
        e.stopPropagation();
        e.preventDefault();
        const x0 = e.clientX;
        const { min, max } = u.scales.x;
        const rect = over.getBoundingClientRect();
        const move = (ev) => {
          const dx = ev.clientX - x0;
          const d = (-dx / rect.width) * (max - min);
          setRange(u, min + d, max + d);
        };
        const up = () => {
          window.removeEventListener("mousemove", move);
          window.removeEventListener("mouseup", up);
        };
        window.addEventListener("mousemove", move);
        window.addEventListener("mouseup", up);
      },
      true
    );
    over.addEventListener(
      "wheel",
      (e) => {
        if (!e.ctrlKey) return;
        e.preventDefault();
        const rect = over.getBoundingClientRect();
        const at = toVal(e.clientX - rect.left);
        const { min, max } = u.scales.x;
        const k = e.deltaY < 0 ? 0.8 : 1.25;
        setRange(u, at - (at - min) * k, at + (max - at) * k);
      },
      { passive: false }
    );
  }

  // A tick label of a log10 axis at 10^v: "1e-5" for a power of ten far from 1.
  function powerTick(v) {
    const x = Math.pow(10, v);
    if (Math.abs(v - Math.round(v)) < 1e-9 && Math.abs(v) >= 4) return "1e" + Math.round(v);
    return format(x);
  }

  // Ticks of a log10 axis at 1, 2 and 5 per decade (every integer multiple within less than two decades).
  function logSplits(u, ai, min, max) {
    const out = [];
    if (!(max > min) || !Number.isFinite(min) || !Number.isFinite(max)) return [];
    const mults = max - min < 2 ? [1, 2, 3, 4, 5, 6, 7, 8, 9] : max - min < 5 ? [1, 2, 5] : [1];
    const step = Math.max(1, Math.ceil((max - min) / 10)); // at most ~10 decades labelled
    for (let d = Math.floor(min); d <= Math.ceil(max); d += mults.length > 1 ? 1 : step) {
      for (const m of mults) {
        const v = d + Math.log10(m);
        if (v >= min && v <= max) out.push(v);
      }
    }
    return out;
  }

  function drawFigure(fig, el) {
    // A logarithmic x axis is drawn as a linear one of log10 x (uPlot's own snaps to decades).
    const toX = fig.logx ? (v) => (v > 0 ? Math.log10(v) : NaN) : (v) => v;
    fig.tables = fig.tables.map((t) => ({
      levels: t.levels.map((lv) => ({ x: decode(lv.x, true).map(toX), y: lv.y.map((y) => decode(y, false)) })),
    }));
    fig.spans = fig.spans.map(([lo, hi, kind]) => [toX(lo), toX(hi), kind]);
    fig.xlog10 = fig.logx;
    fig.logx = false;
    const [min, max] = extent(fig);
    const holder = el.querySelector(".panels");
    const width = Math.max(320, holder.clientWidth || 900);
    const key = fig.link || fig.id;
    if (!groups.has(key)) groups.set(key, []);
    const group = groups.get(key);
    let points = 0;
    const plots = [];
    fig.panels.forEach((panel, pi) => {
      // uPlot numbers a panel's series in the order of its data's columns: table by table, as the
      // tables first appear, each table's series in their order (a band: its low and high columns).
      const tables = [];
      for (const s of panel.series) if (!tables.includes(s.t)) tables.push(s.t);
      const spanGaps = tables.length > 1;
      const configs = [
        { label: fig.xlabel, value: (u, v) => (v == null ? "-" : format(fig.xlog10 ? Math.pow(10, v) : v)) },
      ];
      const bandsOut = [];
      panel.cols = [];
      for (const t of tables) {
        const cols = [];
        for (const s of panel.series) {
          if (s.t !== t) continue;
          const color = COLORS[s.color] || COLORS[1];
          const value = panel.logy ? (u, v) => (v == null ? "-" : format(Math.pow(10, v))) : (u, v) => format(v);
          if (s.hi >= 0) {
            cols.push(s.c, s.hi);
            // One legend entry (the low edge's, its value the band's edges): the high edge follows it.
            configs.push({
              label: s.label,
              stroke: color + "80",
              width: 0.5,
              spanGaps,
              value,
              points: { show: false },
              crossidBandLow: true,
            });
            configs.push({
              label: s.label + " (high)",
              stroke: color + "80",
              width: 0.5,
              spanGaps,
              value,
              points: { show: false },
              crossidBandHigh: true,
            });
            bandsOut.push({ series: [configs.length - 1, configs.length - 2], fill: color + "40" });
            continue;
          }
          cols.push(s.c);
          const line = {
            label: s.label,
            stroke: color,
            width: s.width,
            spanGaps,
            value,
            points: { show: s.style === "points", size: 4, fill: color },
          };
          if (s.style === "impulses") {
            line.paths = uPlot.paths.bars({ size: [0.3, 4] });
            line.fill = color;
          } else if (s.style === "steps") {
            line.paths = uPlot.paths.stepped({ align: 1 });
          } else if (s.style === "points") {
            line.paths = () => null;
          }
          configs.push(line);
        }
        panel.cols.push([t, cols]);
      }
      const last = pi === fig.panels.length - 1;
      const opts = {
        width,
        height: fig.panels.length > 2 ? 200 : 240,
        scales: {
          // The x range is what is asked (the data's extent at first): no rounding out to decades.
          x: { time: false },
          y: {},
        },
        axes: [
          Object.assign(
            { label: last ? fig.xlabel : "", size: last ? 46 : 30, labelFont: "bold 12px sans-serif" },
            fig.xlog10 ? { splits: logSplits, values: (u, splits) => splits.map(powerTick) } : {}
          ),
          Object.assign(
            { label: panel.ylabel, size: 78, labelSize: 16, labelFont: "bold 12px sans-serif" },
            panel.logy ? { splits: logSplits, values: (u, splits) => splits.map(powerTick) } : {}
          ),
        ],
        series: configs,
        bands: bandsOut,
        cursor: {
          sync: { key, setSeries: false },
          drag: { x: true, y: false, setScale: false },
          bind: {
            dblclick: (u) => () => {
              setRange(u, min, max);
              return null;
            },
          },
        },
        hooks: {
          drawClear: [drawSpans],
          draw: [drawLines],
          setSelect: [
            (u) => {
              if (u.select.width > 2) {
                const a = u.posToVal(u.select.left, "x");
                const b = u.posToVal(u.select.left + u.select.width, "x");
                u.setSelect({ left: 0, top: 0, width: 0, height: 0 }, false);
                setRange(u, a, b);
              }
            },
          ],
        },
      };
      const data = panelData(fig, panel, min, max, width);
      points += countPoints(data);
      const div = document.createElement("div");
      holder.appendChild(div);
      const u = new uPlot(opts, data, div);
      // A band's high edge has no legend entry of its own.
      u.root.querySelectorAll(".u-legend .u-series").forEach((row, i) => {
        if (configs[i] && configs[i].crossidBandHigh) row.style.display = "none";
      });
      u.crossid = { fig, panel, group, extent: [min, max] };
      group.push(u);
      plots.push(u);
      navigation(u);
    });
    status.figures.push({ id: fig.id, name: fig.name, panels: fig.panels.length, points });
    return plots;
  }

  function start() {
    const el = document.getElementById("crossid-figures");
    const figs = el ? JSON.parse(el.textContent) : [];
    const all = [];
    for (const fig of figs) {
      const fe = document.getElementById(fig.id);
      try {
        for (const p of drawFigure(fig, fe)) all.push(p);
      } catch (err) {
        status.errors.push(fig.id + ": " + err);
        console.error("crossid: figure " + fig.id + " (" + fig.name + "): " + err);
        const msg = document.createElement("p");
        msg.className = "error";
        msg.textContent = "This figure could not be drawn: " + err;
        fe.appendChild(msg);
      }
    }
    window.addEventListener("resize", () => {
      for (const u of all) {
        const w = Math.max(320, u.root.parentElement.clientWidth);
        u.setSize({ width: w, height: u.height });
      }
    });
    // For a test: the x range of the first plot of each figure in the first linked group, and
    // whether it is zoomed in from the figure's whole extent.
    status.ranges = () => {
      for (const [key, group] of groups) {
        if (key.startsWith("fig")) continue;
        const firsts = [];
        const seen = new Set();
        for (const u of group) {
          if (seen.has(u.crossid.fig.id)) continue;
          seen.add(u.crossid.fig.id);
          const [lo, hi] = u.crossid.extent;
          const { min, max } = u.scales.x;
          firsts.push({ figure: u.crossid.fig.id, min, max, zoomed: max - min < 0.99 * (hi - lo) });
        }
        if (firsts.length > 1) return firsts;
      }
      return [];
    };
    status.ready = true;
  }

  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", start);
  else start();
})();
