// The FluidRoll replay player: draws every controller's robot from the inlined episode data,
// with play/pause, speed, a scrub bar, frame steps, and x(t), phi(t), T_m(t) plots with a cursor.
// No network, no libraries: the data is the JSON in <script id="replay-data"> (schema fluidroll-replay/1).
(function () {
  "use strict";

  var data = JSON.parse(document.getElementById("replay-data").textContent);
  var C = data.controllers;
  var N = data.frames;
  var DT = data.dt;
  var P = data.palette;
  var G = data.geometry;
  var TWO_PI = 2 * Math.PI;

  var LANE_WIDTH = 960;
  var LANE_HEIGHT = 130;
  var PLOT_HEIGHT = 150;
  var PIXELS_PER_METRE = 700.0; // at a 400-pixel picture and the paper's R = 0.145 m, as the videos
  var FLASH_SECONDS = 0.3; // how long a pass over the top stays highlighted

  var state = { frame: 0, playing: false, speed: 1, clock: 0, last: null };

  var el = {
    lanes: document.getElementById("lanes"),
    play: document.getElementById("play"),
    back: document.getElementById("step-back"),
    forward: document.getElementById("step-forward"),
    speed: document.getElementById("speed"),
    scrub: document.getElementById("scrub"),
    clock: document.getElementById("clock"),
    readout: document.querySelector("#readout tbody"),
    events: document.getElementById("events"),
    noEvents: document.getElementById("no-events"),
    plots: {
      x: document.getElementById("plot-x"),
      phi: document.getElementById("plot-phi"),
      torque: document.getElementById("plot-torque")
    }
  };

  function wrap(a) {
    return ((a + Math.PI) % TWO_PI + TWO_PI) % TWO_PI - Math.PI;
  }

  function row(i, frame) {
    return Math.min(frame, C[i].x.length - 1);
  }

  function passesAt(i, frame) {
    return C[i].circulations[row(i, frame)];
  }

  function setupCanvas(canvas, width, height) {
    var ratio = window.devicePixelRatio || 1;
    canvas.width = Math.round(width * ratio);
    canvas.height = Math.round(height * ratio);
    canvas.style.maxWidth = width + "px";
    var ctx = canvas.getContext("2d");
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    return ctx;
  }

  // -- the lanes: one robot per controller, drawn as the videos draw it ----------------------

  var laneCtx = setupCanvas(el.lanes, LANE_WIDTH, LANE_HEIGHT * C.length);
  var trackLength = data.track_length;

  function circle(ctx, x, y, r, fill, stroke, width) {
    ctx.beginPath();
    ctx.arc(x, y, Math.max(r, 0.5), 0, TWO_PI);
    if (fill) { ctx.fillStyle = fill; ctx.fill(); }
    if (stroke) { ctx.strokeStyle = stroke; ctx.lineWidth = width; ctx.stroke(); }
  }

  function drawGround(ctx, top, x, scale, groundY, fontPx) {
    ctx.fillStyle = P.earth;
    ctx.fillRect(0, top + groundY, LANE_WIDTH, LANE_HEIGHT - groundY);
    ctx.strokeStyle = P.ground;
    ctx.lineWidth = 3;
    ctx.beginPath();
    ctx.moveTo(0, top + groundY);
    ctx.lineTo(LANE_WIDTH, top + groundY);
    ctx.stroke();
    var half = LANE_WIDTH / 2 / scale;
    ctx.lineWidth = 2;
    ctx.font = fontPx + "px sans-serif";
    ctx.textAlign = "center";
    ctx.textBaseline = "top";
    for (var k = Math.floor((x - half) / 0.1); k <= Math.ceil((x + half) / 0.1); k++) {
      var sx = LANE_WIDTH / 2 + (k * 0.1 - x) * scale;
      var labelled = ((k % 5) + 5) % 5 === 0;
      ctx.beginPath();
      ctx.moveTo(sx, top + groundY);
      ctx.lineTo(sx, top + groundY + (labelled ? 6 : 3));
      ctx.stroke();
      if (labelled) {
        ctx.fillStyle = P.text;
        ctx.fillText((k * 0.1).toFixed(1) + " m", sx, top + groundY + 7);
      }
    }
  }

  function drawLane(ctx, i, frame) {
    var c = C[i];
    var j = row(i, frame);
    var top = i * LANE_HEIGHT;
    var layout = 120 / 400;
    var scale = PIXELS_PER_METRE * layout * 0.145 / G.body_radius;
    var groundY = Math.round(LANE_HEIGHT * 0.8);
    var cx = LANE_WIDTH / 2;
    var cy = top + groundY - G.body_radius * scale;
    var theta = c.theta[j];
    var phi = c.phi[j];
    var passes = c.circulations[j];
    var fontPx = 12;

    ctx.fillStyle = P.sky;
    ctx.fillRect(0, top, LANE_WIDTH, LANE_HEIGHT);
    drawGround(ctx, top, c.x[j], scale, groundY, fontPx - 2);

    // Carrier, pipe and the spoke turning with theta (clockwise = forward).
    var R = G.body_radius * scale;
    var r = G.pipe_radius * scale;
    var pipe = Math.max(2, (G.body_radius - G.pipe_radius) * scale * 2);
    circle(ctx, cx, cy, r + pipe / 2, P.fluid, P.pipe, 1.5);
    circle(ctx, cx, cy, r - pipe / 2, P.sky, P.pipe, 1.5);
    circle(ctx, cx, cy, R + 1, null, P.shell, 2);
    var sx = cx + R * Math.sin(theta);
    var sy = cy - R * Math.cos(theta);
    ctx.strokeStyle = P.shell;
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    ctx.moveTo(cx, cy);
    ctx.lineTo(sx, sy);
    ctx.stroke();
    circle(ctx, sx, sy, 2, P.shell);
    circle(ctx, cx, cy, 2, P.shell);

    // The core at its absolute angle phi: offset (-r sin phi, r cos phi) on screen (forward, down).
    var kx = cx - r * Math.sin(phi);
    var ky = cy + r * Math.cos(phi);
    var lastPass = c.passes.length ? lastPassBefore(c, frame) : null;
    if (lastPass !== null && (frame - lastPass[0]) * DT < FLASH_SECONDS) {
      circle(ctx, kx, ky, G.core_diameter * scale / 2 + 6, null, P.circulation, 2);
    }
    circle(ctx, kx, ky, Math.max(3, G.core_diameter * scale / 2), passes > 0 ? P.circulation : P.swing);

    // Label, torque gauge, and the readout on the right.
    ctx.textAlign = "left";
    ctx.textBaseline = "top";
    ctx.font = "bold " + fontPx + "px sans-serif";
    ctx.fillStyle = c.color;
    ctx.fillRect(10, top + 8, 10, 10);
    ctx.fillStyle = P.text;
    ctx.fillText(c.name, 26, top + 7);
    ctx.font = fontPx + "px sans-serif";
    var torque = c.torque_mNm[j];
    ctx.fillText("motor torque " + (torque >= 0 ? "+" : "") + torque.toFixed(3) + " mN\u00b7m", 10, top + 25);
    var frac = Math.max(-1, Math.min(1, torque / data.max_torque_mNm));
    var gw = 120, gx = 10, gy = top + 42, gh = 7;
    ctx.fillStyle = P.gauge;
    ctx.fillRect(gx, gy, gw, gh);
    ctx.fillStyle = frac >= 0 ? P.positive : P.negative;
    ctx.fillRect(gx + gw / 2 + Math.min(0, frac) * gw / 2, gy, Math.abs(frac) * gw / 2, gh);
    ctx.fillStyle = P.text;
    ctx.fillRect(gx + gw / 2, gy - 2, 1, gh + 4);

    ctx.textAlign = "right";
    var lines = ["t = " + (frame * DT).toFixed(2) + " s", "x = " + c.x[j].toFixed(3) + " m",
      (passes > 0 ? "circulating, " + passes + (passes > 1 ? " passes" : " pass") : "swinging")];
    for (var k = 0; k < lines.length; k++) {
      ctx.fillText(lines[k], LANE_WIDTH - 10, top + 7 + 16 * k);
    }

    // The race track: everyone's distance on one scale, this lane's robot in its colour.
    var ty = top + LANE_HEIGHT - 5;
    ctx.fillStyle = P.gauge;
    ctx.fillRect(0, ty, LANE_WIDTH, 4);
    var column = function (x) { return Math.max(0, Math.min(1, x / trackLength)) * (LANE_WIDTH - 6); };
    ctx.fillStyle = c.color;
    ctx.fillRect(0, ty, column(c.x[j]), 4);
    ctx.fillStyle = P.ground;
    for (var o = 0; o < C.length; o++) {
      if (o !== i) { ctx.fillRect(column(C[o].x[row(o, frame)]), ty, 2, 4); }
    }
    ctx.fillStyle = c.color;
    ctx.fillRect(column(c.x[j]), ty - 3, 6, 7);
    if (i > 0) {
      ctx.fillStyle = "#787878";
      ctx.fillRect(0, top, LANE_WIDTH, 2);
    }
  }

  function lastPassBefore(c, frame) {
    var found = null;
    for (var k = 0; k < c.passes.length && c.passes[k][0] <= frame; k++) { found = c.passes[k]; }
    return found;
  }

  // -- the plots: static lines drawn once, a cursor and dots on top ---------------------------

  var T_END = (N - 1) * DT;
  var MARGIN = { left: 56, right: 12, top: 10, bottom: 24 };

  function niceTicks(lo, hi, count) {
    var span = hi - lo;
    var step = Math.pow(10, Math.floor(Math.log10(span / count)));
    var candidates = [1, 2, 2.5, 5, 10];
    for (var k = 0; k < candidates.length; k++) {
      if (span / (candidates[k] * step) <= count) { step *= candidates[k]; break; }
    }
    var ticks = [];
    for (var v = Math.ceil(lo / step) * step; v <= hi + 1e-9 * span; v += step) { ticks.push(Math.abs(v) < 1e-12 ? 0 : v); }
    return ticks;
  }

  function makePlot(canvas, series, range, options) {
    var width = LANE_WIDTH, height = PLOT_HEIGHT;
    var ctx = setupCanvas(canvas, width, height);
    var plot = { canvas: canvas, ctx: ctx, series: series, lo: range[0], hi: range[1], options: options || {} };
    plot.px = function (t) { return MARGIN.left + t / T_END * (width - MARGIN.left - MARGIN.right); };
    plot.py = function (v) { return height - MARGIN.bottom - (v - plot.lo) / (plot.hi - plot.lo) * (height - MARGIN.top - MARGIN.bottom); };
    var background = document.createElement("canvas");
    var ratio = window.devicePixelRatio || 1;
    background.width = canvas.width;
    background.height = canvas.height;
    var b = background.getContext("2d");
    b.setTransform(ratio, 0, 0, ratio, 0, 0);
    b.fillStyle = "#ffffff";
    b.fillRect(0, 0, width, height);
    if (plot.options.bands) {
      b.fillStyle = "#ebebeb";
      plot.options.bands.forEach(function (band) {
        b.fillRect(MARGIN.left, plot.py(band[1]), width - MARGIN.left - MARGIN.right, plot.py(band[0]) - plot.py(band[1]));
      });
    }
    b.font = "11px sans-serif";
    b.fillStyle = "#333333";
    b.strokeStyle = "#dddddd";
    b.lineWidth = 1;
    b.textAlign = "right";
    b.textBaseline = "middle";
    (plot.options.yticks || niceTicks(plot.lo, plot.hi, 4)).forEach(function (tick) {
      var v = tick.length ? tick[0] : tick;
      var label = tick.length ? tick[1] : String(Math.round(v * 1000) / 1000);
      b.beginPath();
      b.moveTo(MARGIN.left, plot.py(v));
      b.lineTo(width - MARGIN.right, plot.py(v));
      b.stroke();
      b.fillText(label, MARGIN.left - 5, plot.py(v));
    });
    b.textAlign = "center";
    b.textBaseline = "top";
    niceTicks(0, T_END, 8).forEach(function (t) {
      b.beginPath();
      b.moveTo(plot.px(t), MARGIN.top);
      b.lineTo(plot.px(t), height - MARGIN.bottom);
      b.stroke();
      b.fillText(t.toFixed(1) + " s", plot.px(t), height - MARGIN.bottom + 5);
    });
    series.forEach(function (values, i) {
      b.strokeStyle = C[i].color;
      b.lineWidth = 1.5;
      b.beginPath();
      var pen = false;
      for (var k = 0; k < values.length; k++) {
        var t = k * DT;
        if (plot.options.steps && k > 0) {
          b.lineTo(plot.px(t - DT), plot.py(values[k]));  // T_m[k] is held over the step that ends at k
        }
        var broken = plot.options.wraps && k > 0 && Math.abs(values[k] - values[k - 1]) > Math.PI;
        if (!pen || broken) { b.moveTo(plot.px(t), plot.py(values[k])); pen = true; } else { b.lineTo(plot.px(t), plot.py(values[k])); }
      }
      b.stroke();
      if (plot.options.passes) {
        b.fillStyle = C[i].color;
        C[i].passes.forEach(function (p) { b.fillRect(plot.px(p[0] * DT) - 1, MARGIN.top, 2, 7); });
      }
    });
    plot.background = background;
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
      var j = Math.min(frame, values.length - 1);
      circle(ctx, plot.px(j * DT), plot.py(values[j]), 3.5, C[i].color, "#ffffff", 1);
    });
  }

  var wrapped = C.map(function (c) { return c.phi.map(wrap); });
  var xs = [].concat.apply([], C.map(function (c) { return c.x; }));
  var xLo = Math.min(0, Math.min.apply(null, xs));
  var xHi = Math.max.apply(null, xs);
  var pad = 0.05 * Math.max(xHi - xLo, 0.1);
  var torqueMax = data.max_torque_mNm;
  var plots = [
    makePlot(el.plots.x, C.map(function (c) { return c.x; }), [xLo - pad, xHi + pad]),
    makePlot(el.plots.phi, wrapped, [-Math.PI, Math.PI], {
      wraps: true, passes: true, bands: [[Math.PI / 2, Math.PI], [-Math.PI, -Math.PI / 2]],
      yticks: [[-Math.PI, "\u2212\u03c0"], [-Math.PI / 2, "\u2212\u03c0/2"], [0, "0"], [Math.PI / 2, "\u03c0/2"], [Math.PI, "\u03c0"]]
    }),
    makePlot(el.plots.torque, C.map(function (c) { return c.torque_mNm; }), [-1.08 * torqueMax, 1.08 * torqueMax], { steps: true })
  ];

  // -- the readout and the list of passes ------------------------------------------------

  var cells = C.map(function (c, i) {
    var tr = document.createElement("tr");
    tr.setAttribute("data-controller", String(i));
    var name = document.createElement("td");
    var swatch = document.createElement("span");
    swatch.className = "swatch";
    swatch.style.background = c.color;
    name.appendChild(swatch);
    name.appendChild(document.createTextNode(c.name));
    tr.appendChild(name);
    var out = {};
    ["x", "phi", "torque", "pattern", "passes"].forEach(function (key) {
      var td = document.createElement("td");
      td.className = key;
      tr.appendChild(td);
      out[key] = td;
    });
    el.readout.appendChild(tr);
    return out;
  });

  var allPasses = [];
  C.forEach(function (c, i) { c.passes.forEach(function (p) { allPasses.push({ frame: p[0], count: p[1], controller: i }); }); });
  allPasses.sort(function (a, b) { return a.frame - b.frame || a.controller - b.controller; });
  var shownEvents = -1;

  function updateEvents(frame) {
    var visible = 0;
    while (visible < allPasses.length && allPasses[visible].frame <= frame) { visible++; }
    if (visible !== shownEvents || visible > 0) {
      el.events.textContent = "";
      for (var k = 0; k < visible; k++) {
        var e = allPasses[k];
        var li = document.createElement("li");
        li.textContent = "t = " + (e.frame * DT).toFixed(2) + " s: " + C[e.controller].name + ", pass " + e.count;
        if ((frame - e.frame) * DT < FLASH_SECONDS) { li.className = "recent"; }
        el.events.appendChild(li);
      }
      shownEvents = visible;
    }
    el.noEvents.style.display = visible ? "none" : "";
  }

  function updateReadout(frame) {
    C.forEach(function (c, i) {
      var j = row(i, frame);
      var passes = c.circulations[j];
      cells[i].x.textContent = c.x[j].toFixed(4);
      cells[i].phi.textContent = wrap(c.phi[j]).toFixed(3);
      cells[i].torque.textContent = c.torque_mNm[j].toFixed(3);
      cells[i].pattern.textContent = passes > 0 ? "circulation" : "swing";
      cells[i].pattern.className = "pattern " + (passes > 0 ? "circulation" : "swing");
      cells[i].passes.textContent = String(passes);
    });
  }

  // -- time: play, pause, speed, scrub, step ---------------------------------------------

  function render() {
    var frame = state.frame;
    for (var i = 0; i < C.length; i++) { drawLane(laneCtx, i, frame); }
    plots.forEach(function (plot) { drawPlot(plot, frame); });
    updateReadout(frame);
    updateEvents(frame);
    el.scrub.value = String(frame);
    el.clock.textContent = "t = " + (frame * DT).toFixed(2) + " s";
    document.body.setAttribute("data-frame", String(frame));
  }

  function seek(frame) {
    state.frame = Math.max(0, Math.min(N - 1, Math.round(frame)));
    state.clock = state.frame * DT;
    render();
  }

  function tick(now) {
    if (!state.playing) { return; }
    if (state.last !== null) { state.clock += (now - state.last) / 1000 * state.speed; }
    state.last = now;
    var frame = Math.floor(state.clock / DT + 1e-9);
    if (frame >= N - 1) {
      frame = N - 1;
      pause();
    }
    if (frame !== state.frame) {
      state.frame = frame;
      render();
    }
    if (state.playing) { window.requestAnimationFrame(tick); }
  }

  function play() {
    if (state.frame >= N - 1) { seek(0); }
    state.playing = true;
    state.last = null;
    el.play.textContent = "Pause";
    document.body.setAttribute("data-playing", "true");
    window.requestAnimationFrame(tick);
  }

  function pause() {
    state.playing = false;
    el.play.textContent = "Play";
    document.body.setAttribute("data-playing", "false");
  }

  function step(by) {
    pause();
    seek(state.frame + by);
  }

  el.scrub.max = String(N - 1);
  el.play.addEventListener("click", function () { if (state.playing) { pause(); } else { play(); } });
  el.back.addEventListener("click", function () { step(-1); });
  el.forward.addEventListener("click", function () { step(1); });
  el.speed.addEventListener("change", function () { state.speed = Number(el.speed.value); });
  el.scrub.addEventListener("input", function () { pause(); seek(Number(el.scrub.value)); });
  plots.forEach(function (plot) {
    plot.canvas.addEventListener("click", function (event) {
      var box = plot.canvas.getBoundingClientRect();
      var x = (event.clientX - box.left) * LANE_WIDTH / box.width;
      var t = (x - MARGIN.left) / (LANE_WIDTH - MARGIN.left - MARGIN.right) * T_END;
      pause();
      seek(t / DT);
    });
  });
  document.addEventListener("keydown", function (event) {
    if (event.target && (event.target.tagName === "SELECT" || event.target.tagName === "INPUT")) { return; }
    if (event.key === " ") { event.preventDefault(); if (state.playing) { pause(); } else { play(); } }
    else if (event.key === "ArrowRight") { event.preventDefault(); step(1); }
    else if (event.key === "ArrowLeft") { event.preventDefault(); step(-1); }
    else if (event.key === "Home") { step(-N); }
    else if (event.key === "End") { step(N); }
  });

  seek(0);
  document.body.setAttribute("data-ready", "true");
}());
