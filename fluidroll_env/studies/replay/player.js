// The FluidRoll replay player: draws every controller's robot from the inlined episode data,
// with play/pause, speed, a scrub bar, frame steps, and x(t), phi(t), T_m(t) plots with a cursor.
// No network, no libraries: the data is the JSON in <script id="replay-data"> (its schema is the
// element's data-schema). Data that cannot be drawn is refused with a message naming what is wrong
// (check.js checks it); the plots are plots.js's.
// window.fluidrollReplay exposes what the page drew (lane texts, label boxes, layout) for scripts and tests.
(function () {
  "use strict";

  var TWO_PI = 2 * Math.PI;
  var FONT_PX = 12; // every text on the canvases, in CSS pixels
  var PLOT_HEIGHT = 150; // CSS pixels
  var SCALE_AT_PAPER_RADIUS = 210.0; // pixels per metre of a lane at the paper's R = 0.145 m
  var FLASH_SECONDS = 0.3; // how long a pass over the top stays highlighted
  var EVENTS_SHOWN = 40; // the latest passes listed; earlier ones are counted

  var body = document.body;
  var problem = document.getElementById("problem");
  var inspect = { lanes: [], plots: {}, layout: null };
  window.fluidrollReplay = inspect;

  function fail(message) {
    problem.textContent = message;
    problem.hidden = false;
    body.classList.add("failed");
    body.setAttribute("data-error", message);
    body.setAttribute("data-ready", "error");
  }

  window.addEventListener("error", function (event) {
    fail("The replay stopped: " + (event.message || "an error in the player") + ".");
  });

  var source = document.getElementById("replay-data");
  var data;
  try {
    var parsed;
    try {
      parsed = JSON.parse(source.textContent);
    } catch (e) {
      throw new Error("the episode data is not valid JSON (" + e.message + "); the file may be truncated or altered");
    }
    data = fluidrollReplayCheck(parsed, source.getAttribute("data-schema"));
  } catch (e) {
    fail("This replay cannot be shown: " + e.message + ".");
    return;
  }

  var C = data.controllers;
  var N = data.frames;
  var DT = data.dt;
  var P = data.palette;
  var G = data.geometry;
  var TERRAIN = data.terrain || null;
  var T_END = Math.max((N - 1) * DT, DT);

  var state = { frame: 0, playing: false, speed: 1, clock: 0, last: null };

  var el = {
    lanes: document.getElementById("lanes"),
    trackCaption: document.getElementById("track-caption"),
    play: document.getElementById("play"),
    back: document.getElementById("step-back"),
    forward: document.getElementById("step-forward"),
    speed: document.getElementById("speed"),
    scrub: document.getElementById("scrub"),
    clock: document.getElementById("clock"),
    readout: document.querySelector("#readout tbody"),
    events: document.getElementById("events"),
    earlier: document.getElementById("events-earlier"),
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

  function ended(i, frame) {
    return C[i].end !== null && frame >= C[i].end.frame;
  }

  function endText(c) {
    return "ended at " + (c.end.frame * DT).toFixed(2) + " s: " + c.end.reason;
  }

  // The number of entries of the sorted ``keys`` at or below ``value`` (binary search).
  function countUpTo(keys, value) {
    var lo = 0, hi = keys.length;
    while (lo < hi) {
      var mid = (lo + hi) >> 1;
      if (keys[mid] <= value) { lo = mid + 1; } else { hi = mid; }
    }
    return lo;
  }

  function interp(xs, ys, x) {
    var k = countUpTo(xs, x);
    if (k <= 0) { return ys[0]; }
    if (k >= xs.length) { return ys[xs.length - 1]; }
    var a = xs[k - 1], b = xs[k];
    return ys[k - 1] + (ys[k] - ys[k - 1]) * (x - a) / (b - a);
  }

  function decimalsOf(step) {
    var d = 0;
    while (d < 6 && Math.abs(Math.round(step * Math.pow(10, d)) - step * Math.pow(10, d)) > 1e-6) { d++; }
    return d;
  }

  // A canvas drawn in CSS pixels: its backing store holds the device pixel ratio's worth of pixels.
  function setupCanvas(canvas, height) {
    var ratio = window.devicePixelRatio || 1;
    canvas.style.height = height + "px";
    var width = Math.max(1, canvas.clientWidth);
    canvas.width = Math.round(width * ratio);
    canvas.height = Math.round(height * ratio);
    var ctx = canvas.getContext("2d");
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    return { ctx: ctx, width: width, height: height, ratio: ratio };
  }

  function circle(ctx, x, y, r, fill, stroke, width) {
    ctx.beginPath();
    ctx.arc(x, y, Math.max(r, 0.5), 0, TWO_PI);
    if (fill) { ctx.fillStyle = fill; ctx.fill(); }
    if (stroke) { ctx.strokeStyle = stroke; ctx.lineWidth = width; ctx.stroke(); }
  }

  // -- the lanes: one robot per controller, drawn as the videos draw it ----------------------

  var lane = null; // the lanes' layout, set by layout()
  var trackSpan = data.track_length - data.track_start;

  // A tick label centred at sx, or nothing where it would be cut at the lane's edges.
  function tickLabel(ctx, text, sx, y, record) {
    var w = ctx.measureText(text).width;
    if (sx - w / 2 < 2 || sx + w / 2 > lane.width - 2) { return; }
    ctx.fillText(text, sx, y);
    record.push({ text: text, left: sx - w / 2, right: sx + w / 2, top: y, bottom: y + FONT_PX });
  }

  function labelTop(y, top) {
    return Math.min(y, top + lane.height - 9 - FONT_PX);
  }

  function drawFlatGround(ctx, top, x, record) {
    var W = lane.width, gy = top + lane.groundY, scale = lane.scale;
    ctx.fillStyle = P.earth;
    ctx.fillRect(0, gy, W, lane.height - lane.groundY);
    ctx.strokeStyle = P.ground;
    ctx.lineWidth = 3;
    ctx.beginPath();
    ctx.moveTo(0, gy);
    ctx.lineTo(W, gy);
    ctx.stroke();
    var half = W / 2 / scale;
    ctx.lineWidth = 2;
    ctx.fillStyle = P.text;
    ctx.font = (FONT_PX - 1) + "px sans-serif";
    ctx.textAlign = "center";
    ctx.textBaseline = "top";
    for (var k = Math.floor((x - half) / 0.1); k <= Math.ceil((x + half) / 0.1); k++) {
      var sx = W / 2 + (k * 0.1 - x) * scale;
      var labelled = ((k % 5) + 5) % 5 === 0;
      ctx.beginPath();
      ctx.moveTo(sx, gy);
      ctx.lineTo(sx, gy + (labelled ? 6 : 3));
      ctx.stroke();
      if (labelled) { tickLabel(ctx, (k * 0.1).toFixed(1) + " m", sx, labelTop(gy + 7, top), record); }
    }
  }

  // The terrain's ground under and around a carrier whose centre is at X, drawn with the centre at (cx, cy).
  function drawTerrain(ctx, top, X, cx, cy, record) {
    var W = lane.width, scale = lane.scale;
    var hNow = interp(TERRAIN.X, TERRAIN.h, X);
    var half = W / 2 / scale + G.body_radius;
    var gx = TERRAIN.ground_x, gyv = TERRAIN.ground_y;
    var a = Math.max(0, countUpTo(gx, X - half) - 1), b = Math.min(gx.length, countUpTo(gx, X + half) + 1);
    var stride = Math.max(1, Math.floor((b - a) / (2 * W)));
    var sx = function (v) { return cx + (v - X) * scale; };
    var sy = function (v) { return cy - (v - hNow) * scale; };
    ctx.beginPath();
    ctx.moveTo(sx(gx[a]), sy(gyv[a]));
    for (var k = a + stride; k < b; k += stride) { ctx.lineTo(sx(gx[k]), sy(gyv[k])); }
    ctx.lineTo(sx(gx[b - 1]), sy(gyv[b - 1]));
    var line = new Path2D();
    line.moveTo(sx(gx[a]), sy(gyv[a]));
    for (k = a + stride; k < b; k += stride) { line.lineTo(sx(gx[k]), sy(gyv[k])); }
    line.lineTo(sx(gx[b - 1]), sy(gyv[b - 1]));
    ctx.lineTo(sx(gx[b - 1]), top + lane.height);
    ctx.lineTo(sx(gx[a]), top + lane.height);
    ctx.closePath();
    ctx.fillStyle = P.earth;
    ctx.fill();
    ctx.strokeStyle = P.ground;
    ctx.lineWidth = 3;
    ctx.stroke(line);
    ctx.lineWidth = 2;
    ctx.fillStyle = P.text;
    ctx.font = (FONT_PX - 1) + "px sans-serif";
    ctx.textAlign = "center";
    ctx.textBaseline = "top";
    for (var t = Math.ceil((X - half) / 0.1); t <= Math.floor((X + half) / 0.1); t++) {
      var tx = sx(t * 0.1), ty = sy(interp(gx, gyv, t * 0.1));
      var labelled = ((t % 5) + 5) % 5 === 0;
      ctx.beginPath();
      ctx.moveTo(tx, ty);
      ctx.lineTo(tx, ty + (labelled ? 6 : 3));
      ctx.stroke();
      if (labelled) { tickLabel(ctx, "X " + (t * 0.1).toFixed(1) + " m", tx, labelTop(ty + 7, top), record); }
    }
    return hNow;
  }

  function drawLane(ctx, i, frame) {
    var c = C[i];
    var j = row(i, frame);
    var over = ended(i, frame);
    var W = lane.width, H = lane.height, scale = lane.scale;
    var top = i * H;
    var cx = W / 2;
    var cy = top + lane.groundY - G.body_radius * scale;
    var theta = c.theta[j];
    var phi = c.phi[j];
    var passes = c.circulations[j];
    var labels = [];

    ctx.save();
    ctx.beginPath();
    ctx.rect(0, top, W, H);
    ctx.clip();
    ctx.fillStyle = P.sky;
    ctx.fillRect(0, top, W, H);
    var hNow = null;
    if (TERRAIN) { hNow = drawTerrain(ctx, top, c.X[j], cx, cy, labels); } else { drawFlatGround(ctx, top, c.x[j], labels); }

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
    var last = c.passes.length ? countUpTo(c.passFrames, j) : 0;
    if (!over && last > 0 && (frame - c.passes[last - 1][0]) * DT < FLASH_SECONDS) {
      circle(ctx, kx, ky, G.core_diameter * scale / 2 + 6, null, P.circulation, 2);
    }
    circle(ctx, kx, ky, Math.max(3, G.core_diameter * scale / 2), passes > 0 ? P.circulation : P.swing);

    // Label, torque gauge, and the readout on the right.
    ctx.textAlign = "left";
    ctx.textBaseline = "top";
    ctx.font = "bold " + FONT_PX + "px sans-serif";
    ctx.fillStyle = c.color;
    ctx.fillRect(10, top + 8, 10, 10);
    ctx.fillStyle = P.text;
    ctx.fillText(c.name, 26, top + 7);
    ctx.font = FONT_PX + "px sans-serif";
    var torque = c.torque_mNm[j];
    var off = over && frame > c.end.frame; // the last step's torque acted until the end instant, none after it
    var torqueText = off ? "motor off (episode over)" :
      "motor torque " + (torque >= 0 ? "+" : "") + torque.toFixed(3) + " mN\u00b7m";
    ctx.fillText(torqueText, 10, top + 24);
    var frac = off ? 0 : Math.max(-1, Math.min(1, torque / data.max_torque_mNm));
    var gw = 120, gx = 10, gy = top + 41, gh = 7;
    ctx.fillStyle = P.gauge;
    ctx.fillRect(gx, gy, gw, gh);
    ctx.fillStyle = frac >= 0 ? P.positive : P.negative;
    ctx.fillRect(gx + gw / 2 + Math.min(0, frac) * gw / 2, gy, Math.abs(frac) * gw / 2, gh);
    ctx.fillStyle = P.text;
    ctx.fillRect(gx + gw / 2, gy - 2, 1, gh + 4);

    ctx.textAlign = "right";
    var lines = ["t = " + (j * DT).toFixed(2) + " s", "x = " + c.x[j].toFixed(4) + " m",
      (over ? "ended" : passes > 0 ? "circulating, " + passes + (passes > 1 ? " passes" : " pass") : "swinging")];
    if (TERRAIN) { lines.push("X = " + c.X[j].toFixed(3) + " m, h = " + (hNow >= 0 ? "+" : "") + hNow.toFixed(3) + " m"); }
    var block = 0;
    for (var k = 0; k < lines.length; k++) { block = Math.max(block, ctx.measureText(lines[k]).width); }
    ctx.fillStyle = "rgba(246, 248, 252, 0.85)"; // the texts stay readable over a ground that rises behind them
    ctx.fillRect(W - 14 - block, top + 5, block + 8, 15 * lines.length + 2);
    ctx.fillStyle = P.text;
    for (k = 0; k < lines.length; k++) { ctx.fillText(lines[k], W - 10, top + 7 + 15 * k); }

    // The race track: everyone's distance on one scale, this lane's robot in its colour, filled from x = 0.
    var ty = top + H - 5;
    var column = function (x) { return Math.max(0, Math.min(1, (x - data.track_start) / trackSpan)) * (W - 6); };
    var mine = column(c.x[j]), zero = column(0);
    ctx.fillStyle = P.gauge;
    ctx.fillRect(0, ty, W, 4);
    ctx.fillStyle = c.color;
    ctx.fillRect(Math.min(zero, mine), ty, Math.abs(mine - zero), 4);
    if (data.track_start < 0) {
      ctx.fillStyle = P.text;
      ctx.fillRect(zero, ty - 2, 1, 6);
    }
    ctx.fillStyle = P.ground;
    for (var o = 0; o < C.length; o++) {
      if (o !== i) { ctx.fillRect(column(C[o].x[row(o, frame)]), ty, 2, 4); }
    }
    ctx.fillStyle = c.color;
    ctx.fillRect(mine, ty - 3, 6, 7);

    // An episode that has ended: greyed, frozen at its last instant, and saying so.
    if (over) {
      ctx.fillStyle = "rgba(255, 255, 255, 0.6)";
      ctx.fillRect(0, top, W, H);
      ctx.font = "bold " + FONT_PX + "px sans-serif";
      ctx.textAlign = "center";
      ctx.textBaseline = "middle";
      var text = endText(c);
      var w = ctx.measureText(text).width + 12;
      var my = top + lane.groundY - G.body_radius * scale;
      ctx.fillStyle = P.sky;
      ctx.fillRect(cx - w / 2, my - 10, w, 20);
      ctx.strokeStyle = P.ground;
      ctx.lineWidth = 1;
      ctx.strokeRect(cx - w / 2, my - 10, w, 20);
      ctx.fillStyle = P.text;
      ctx.fillText(text, cx, my);
      lines.push(text);
    }
    if (i > 0) {
      ctx.fillStyle = "#787878";
      ctx.fillRect(0, top, W, 2);
    }
    ctx.restore();
    inspect.lanes[i] = { lines: [c.name, torqueText].concat(lines), labels: labels, ended: over,
      centre: [cx, cy - top], X: TERRAIN ? c.X[j] : null, h: hNow };
  }

  // -- the plots (plots.js) -------------------------------------------------------------------

  var plotting = fluidrollReplayPlots({ C: C, N: N, DT: DT, T_END: T_END, FONT_PX: FONT_PX, PLOT_HEIGHT: PLOT_HEIGHT,
    setupCanvas: setupCanvas, circle: circle, decimalsOf: decimalsOf, row: row, ended: ended, inspect: inspect });
  var makePlot = plotting.makePlot, drawPlot = plotting.drawPlot, extent = plotting.extent;

  C.forEach(function (c) { c.passFrames = c.passes.map(function (p) { return p[0]; }); });
  var wrapped = C.map(function (c) { return c.phi.map(wrap); });
  var xRange = extent(C.map(function (c) { return c.x; }));
  var xLo = Math.min(0, xRange[0]), xHi = Math.max(xRange[1], xLo + 0.1);
  var pad = 0.05 * Math.max(xHi - xLo, 0.1);
  var torqueMax = data.max_torque_mNm;
  var plots = [];

  function buildPlots() {
    plots = [
      makePlot("x", el.plots.x, C.map(function (c) { return c.x; }), [xLo - pad, xHi + pad]),
      makePlot("phi", el.plots.phi, wrapped, [-Math.PI, Math.PI], {
        wraps: true, passes: true, bands: [[Math.PI / 2, Math.PI], [-Math.PI, -Math.PI / 2]],
        yticks: [[-Math.PI, "\u2212\u03c0"], [-Math.PI / 2, "\u2212\u03c0/2"], [0, "0"], [Math.PI / 2, "\u03c0/2"],
          [Math.PI, "\u03c0"]]
      }),
      makePlot("torque", el.plots.torque, C.map(function (c) { return c.torque_mNm; }),
        [-1.08 * torqueMax, 1.08 * torqueMax], { steps: true })
    ];
  }

  var laneCtx = null;

  function layout() {
    var width = Math.max(1, el.lanes.clientWidth);
    var height = width < 600 ? 160 : 130; // narrow lanes are taller: their texts need the room
    var box = setupCanvas(el.lanes, height * C.length);
    laneCtx = box.ctx;
    lane = { width: box.width, height: height, groundY: Math.round(0.8 * height), ratio: box.ratio,
      scale: SCALE_AT_PAPER_RADIUS * 0.145 / G.body_radius };
    inspect.layout = lane;
    buildPlots();
  }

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
    var out = { row: tr };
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
  var passFrames = allPasses.map(function (e) { return e.frame; });
  var shownEvents = null;

  function updateEvents(frame) {
    var visible = countUpTo(passFrames, frame);
    var recentFrom = countUpTo(passFrames, frame - FLASH_SECONDS / DT);
    var key = visible + "/" + recentFrom;
    if (key === shownEvents) { return; }
    shownEvents = key;
    var first = Math.max(0, visible - EVENTS_SHOWN);
    el.events.textContent = "";
    el.events.start = first + 1;
    for (var k = first; k < visible; k++) {
      var e = allPasses[k];
      var li = document.createElement("li");
      li.textContent = "t = " + (e.frame * DT).toFixed(2) + " s: " + C[e.controller].name + ", pass " + e.count;
      if (k >= recentFrom) { li.className = "recent"; }
      el.events.appendChild(li);
    }
    el.earlier.hidden = first === 0;
    el.earlier.textContent = first ? first + " earlier pass" + (first > 1 ? "es" : "") + " (the latest " +
      EVENTS_SHOWN + " are listed)" : "";
    el.noEvents.style.display = visible ? "none" : "";
  }

  function updateReadout(frame) {
    C.forEach(function (c, i) {
      var j = row(i, frame);
      var passes = c.circulations[j];
      var over = ended(i, frame);
      cells[i].x.textContent = c.x[j].toFixed(4);
      cells[i].phi.textContent = wrap(c.phi[j]).toFixed(3);
      cells[i].torque.textContent = over && frame > c.end.frame ? "\u2013" : c.torque_mNm[j].toFixed(3);
      var pattern = passes > 0 ? "circulation" : "swing";
      cells[i].pattern.textContent = over ? endText(c) : pattern;
      cells[i].pattern.className = "pattern " + (over ? "ended" : pattern);
      cells[i].passes.textContent = String(passes);
      cells[i].row.className = over ? "ended" : "";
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
    body.setAttribute("data-frame", String(frame));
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
    body.setAttribute("data-playing", "true");
    window.requestAnimationFrame(tick);
  }

  function pause() {
    state.playing = false;
    el.play.textContent = "Play";
    body.setAttribute("data-playing", "false");
  }

  function step(by) {
    pause();
    seek(state.frame + by);
  }

  el.trackCaption.textContent = "The strip along each lane's bottom is the race: every robot's x on one scale, from " +
    data.track_start.toFixed(1) + " m at its left end to " + data.track_length.toFixed(1) + " m at its right" +
    (data.track_start < 0 ? " (a tick marks x = 0)" : "") + "; this lane's robot in its colour." +
    (C.some(function (c) { return c.end; }) ? " A greyed lane's episode has ended: it stays as it ended." : "");
  el.scrub.max = String(N - 1);
  el.play.addEventListener("click", function () { if (state.playing) { pause(); } else { play(); } });
  el.back.addEventListener("click", function () { step(-1); });
  el.forward.addEventListener("click", function () { step(1); });
  el.speed.addEventListener("change", function () { state.speed = Number(el.speed.value); });
  el.scrub.addEventListener("input", function () { pause(); seek(Number(el.scrub.value)); });
  Object.keys(el.plots).forEach(function (name, k) {
    el.plots[name].addEventListener("click", function (event) {
      var plot = plots[k], box = plot.canvas.getBoundingClientRect();
      var x = (event.clientX - box.left) * plot.width / box.width;
      pause();
      seek((x - plot.left) / (plot.right - plot.left) * T_END / DT);
    });
  });
  document.addEventListener("keydown", function (event) {
    if (event.target && (event.target.tagName === "SELECT" || event.target.tagName === "INPUT")) { return; }
    if (event.key === " ") { event.preventDefault(); if (state.playing) { pause(); } else { play(); } }
    else if (event.key === "ArrowRight") { event.preventDefault(); step(1); }
    else if (event.key === "ArrowLeft") { event.preventDefault(); step(-1); }
    else if (event.key === "Home") { event.preventDefault(); step(-N); }
    else if (event.key === "End") { event.preventDefault(); step(N); }
  });
  var resizing = null;
  window.addEventListener("resize", function () {
    window.clearTimeout(resizing);
    resizing = window.setTimeout(function () { layout(); render(); }, 100);
  });

  try {
    layout();
    seek(0);
  } catch (e) {
    fail("This replay cannot be shown: " + e.message + ".");
    return;
  }
  body.setAttribute("data-ready", "true");
}());
