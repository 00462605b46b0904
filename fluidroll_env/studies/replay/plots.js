// The FluidRoll replay player's plots (loaded before player.js): a series against time with a cursor and dots,
// drawn once per size onto a background canvas. Long series are drawn from each pixel column's extremes.
// `fluidrollReplayPlots(env)` takes what the player knows (env: C, N, DT, T_END, FONT_PX, PLOT_HEIGHT, and
// its helpers setupCanvas, circle, decimalsOf, row, ended, inspect) and returns {makePlot, drawPlot, extent}.
function fluidrollReplayPlots(env) {
  "use strict";

  var C = env.C, N = env.N, DT = env.DT, T_END = env.T_END, FONT_PX = env.FONT_PX, PLOT_HEIGHT = env.PLOT_HEIGHT;
  var setupCanvas = env.setupCanvas, circle = env.circle, decimalsOf = env.decimalsOf, row = env.row;
  var ended = env.ended, inspect = env.inspect;

  var MARGIN = { left: 56, right: 14, top: 10, bottom: 24 };

  function niceTicks(lo, hi, count) {
    var span = hi - lo;
    var step = Math.pow(10, Math.floor(Math.log10(span / count)));
    var candidates = [1, 2, 2.5, 5, 10];
    for (var k = 0; k < candidates.length; k++) {
      if (span / (candidates[k] * step) <= count) { step *= candidates[k]; break; }
    }
    var ticks = [];
    for (var n = Math.ceil(lo / step - 1e-9); n * step <= hi + 1e-9 * span; n++) {
      var v = n * step;
      ticks.push(Math.abs(v) < 1e-12 * Math.max(1, span) ? 0 : v);
    }
    return { values: ticks, step: step };
  }

  // The range of every value of every series (no spread of arguments: any length).
  function extent(series) {
    var lo = Infinity, hi = -Infinity;
    series.forEach(function (values) {
      for (var k = 0; k < values.length; k++) {
        if (values[k] < lo) { lo = values[k]; }
        if (values[k] > hi) { hi = values[k]; }
      }
    });
    return [lo, hi];
  }

  // One series as a path: every point, or, with more points than 3 per pixel, each pixel column's first,
  // lowest, highest and last value (the plotted shape stays the same; the readouts use every value).
  function tracePath(b, plot, values, options) {
    var n = values.length, columns = plot.right - plot.left;
    b.beginPath();
    if (n > 3 * columns) {
      var perColumn = (N - 1) / columns, prevLast = null;
      for (var c = 0; c <= columns; c++) {
        var a = Math.round(c * perColumn), e = Math.min(n, Math.round((c + 1) * perColumn));
        if (a >= n) { break; }
        e = Math.max(e, a + 1);
        var lo = values[a], hi = values[a];
        for (var k = a; k < e; k++) { if (values[k] < lo) { lo = values[k]; } if (values[k] > hi) { hi = values[k]; } }
        var x = plot.left + c;
        var first = values[a], last = values[e - 1];
        var broken = prevLast === null || (options.wraps && Math.abs(first - prevLast) > Math.PI);
        if (broken) { b.moveTo(x, plot.py(first)); } else { b.lineTo(x, plot.py(first)); }
        b.lineTo(x, plot.py(lo));
        b.lineTo(x, plot.py(hi));
        b.lineTo(x + 0.5, plot.py(last));
        prevLast = last;
      }
      return;
    }
    for (var j = 0; j < n; j++) {
      var t = j * DT;
      if (options.steps && j > 0) { b.lineTo(plot.px(t - DT), plot.py(values[j])); } // T_m[j] is held over step j
      var wrapped = options.wraps && j > 0 && Math.abs(values[j] - values[j - 1]) > Math.PI;
      if (j === 0 || wrapped) { b.moveTo(plot.px(t), plot.py(values[j])); } else { b.lineTo(plot.px(t), plot.py(values[j])); }
    }
  }

  function makePlot(name, canvas, series, range, options) {
    options = options || {};
    var box = setupCanvas(canvas, PLOT_HEIGHT);
    var width = box.width, height = box.height;
    var plot = { name: name, canvas: canvas, ctx: box.ctx, series: series, lo: range[0], hi: range[1], width: width,
      left: MARGIN.left, right: Math.max(MARGIN.left + 10, width - MARGIN.right), labels: [] };
    plot.px = function (t) { return plot.left + t / T_END * (plot.right - plot.left); };
    plot.py = function (v) {
      return height - MARGIN.bottom - (v - plot.lo) / (plot.hi - plot.lo) * (height - MARGIN.top - MARGIN.bottom);
    };
    var background = document.createElement("canvas");
    background.width = canvas.width;
    background.height = canvas.height;
    var b = background.getContext("2d");
    b.setTransform(box.ratio, 0, 0, box.ratio, 0, 0);
    b.fillStyle = "#ffffff";
    b.fillRect(0, 0, width, height);
    if (options.bands) {
      b.fillStyle = "#ebebeb";
      options.bands.forEach(function (band) {
        b.fillRect(plot.left, plot.py(band[1]), plot.right - plot.left, plot.py(band[0]) - plot.py(band[1]));
      });
    }
    b.font = (FONT_PX - 1) + "px sans-serif";
    b.fillStyle = "#333333";
    b.strokeStyle = "#dddddd";
    b.lineWidth = 1;
    b.textAlign = "right";
    b.textBaseline = "middle";
    var yticks = options.yticks;
    if (!yticks) {
      var ny = niceTicks(plot.lo, plot.hi, 4), dy = decimalsOf(ny.step);
      yticks = ny.values.map(function (v) { return [v, v.toFixed(dy)]; });
    }
    yticks.forEach(function (tick) {
      b.beginPath();
      b.moveTo(plot.left, plot.py(tick[0]));
      b.lineTo(plot.right, plot.py(tick[0]));
      b.stroke();
      b.fillText(tick[1], plot.left - 5, plot.py(tick[0]));
    });
    b.textBaseline = "top";
    var nt = niceTicks(0, T_END, Math.max(2, Math.floor((plot.right - plot.left) / 80)));
    var dt = decimalsOf(nt.step);
    nt.values.forEach(function (t) {
      var x = plot.px(t), text = t.toFixed(dt) + " s", w = b.measureText(text).width;
      b.beginPath();
      b.moveTo(x, MARGIN.top);
      b.lineTo(x, height - MARGIN.bottom);
      b.stroke();
      var left = Math.max(0, Math.min(width - w, x - w / 2)); // the last label ends inside the plot
      b.textAlign = "left";
      b.fillText(text, left, height - MARGIN.bottom + 5);
      plot.labels.push({ text: text, left: left, right: left + w });
    });
    series.forEach(function (values, i) {
      b.strokeStyle = C[i].color;
      b.lineWidth = 1.5;
      tracePath(b, plot, values, options);
      b.stroke();
      if (options.passes) {
        b.fillStyle = C[i].color;
        C[i].passes.forEach(function (p) { b.fillRect(plot.px(p[0] * DT) - 1, MARGIN.top, 2, 7); });
      }
      if (C[i].end) { // a cross where the episode ended early
        var ex = plot.px(C[i].end.frame * DT), ey = plot.py(values[C[i].end.frame]);
        b.strokeStyle = C[i].color;
        b.lineWidth = 2;
        b.beginPath();
        b.moveTo(ex - 5, ey - 5); b.lineTo(ex + 5, ey + 5);
        b.moveTo(ex - 5, ey + 5); b.lineTo(ex + 5, ey - 5);
        b.stroke();
      }
    });
    plot.background = background;
    inspect.plots[name] = { width: width, height: height, labels: plot.labels, ratio: box.ratio };
    return plot;
  }

  function drawPlot(plot, frame) {
    var ctx = plot.ctx;
    ctx.save();
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.drawImage(plot.background, 0, 0);
    ctx.restore();
    var x = plot.px(frame * DT);
    ctx.strokeStyle = "#000000";
    ctx.lineWidth = 1;
    ctx.beginPath();
    ctx.moveTo(x, MARGIN.top);
    ctx.lineTo(x, PLOT_HEIGHT - MARGIN.bottom);
    ctx.stroke();
    plot.series.forEach(function (values, i) {
      var j = row(i, frame);
      circle(ctx, plot.px(j * DT), plot.py(values[j]), 3.5, ended(i, frame) ? "#9a9a9a" : C[i].color, "#ffffff", 1);
    });
  }


  return { makePlot: makePlot, drawPlot: drawPlot, extent: extent };
}
