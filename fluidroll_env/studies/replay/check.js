// The FluidRoll replay player's check of the inlined episode data (loaded before player.js): every field
// the player reads, with a message naming the first thing that is wrong (field, controller, index, value).
var fluidrollReplayCheck = (function () {
  "use strict";

  var PALETTE_KEYS = ["sky", "earth", "ground", "shell", "pipe", "fluid", "swing", "circulation", "text",
    "positive", "negative", "gauge"];

  function check(ok, message) {
    if (!ok) { throw new Error(message); }
  }

  function isNumber(v) {
    return typeof v === "number" && isFinite(v);
  }

  function isWhole(v) {
    return isNumber(v) && Math.round(v) === v;
  }

  function checkSeries(owner, key, values, length, dt, whole) {
    check(Array.isArray(values), owner + ": '" + key + "' is missing or not a list of numbers");
    check(length === null || values.length === length,
      owner + ": '" + key + "' has " + values.length + " values where 'x' has " + length);
    for (var k = 0; k < values.length; k++) {
      if (!(whole ? isWhole(values[k]) : isNumber(values[k]))) {
        throw new Error(owner + ": " + key + "[" + k + "] (t = " + (k * dt).toFixed(2) + " s) is " +
          JSON.stringify(values[k]) + ", not a " + (whole ? "whole number" : "finite number"));
      }
    }
  }

  function checkData(d, schema) {
    check(d !== null && typeof d === "object" && !Array.isArray(d), "the episode data is not an object");
    check(d.schema === schema, "the episode data has schema " + JSON.stringify(d.schema) + "; this player reads " +
      JSON.stringify(schema));
    check(isWhole(d.frames) && d.frames >= 1, "'frames' is " + JSON.stringify(d.frames) + ", not a whole number >= 1");
    check(isNumber(d.dt) && d.dt > 0, "'dt' is " + JSON.stringify(d.dt) + ", not a positive number of seconds");
    ["max_torque_mNm", "track_length", "track_start"].forEach(function (key) {
      check(isNumber(d[key]), "'" + key + "' is " + JSON.stringify(d[key]) + ", not a finite number");
    });
    check(d.max_torque_mNm > 0, "'max_torque_mNm' must be positive, got " + d.max_torque_mNm);
    check(d.track_length > d.track_start, "the track ends ('track_start', 'track_length') are out of order");
    check(d.geometry && typeof d.geometry === "object", "'geometry' is missing");
    ["body_radius", "pipe_radius", "core_diameter"].forEach(function (key) {
      check(isNumber(d.geometry[key]) && d.geometry[key] > 0,
        "geometry '" + key + "' is " + JSON.stringify(d.geometry[key]) + ", not a positive length");
    });
    check(d.palette && typeof d.palette === "object", "'palette' is missing");
    PALETTE_KEYS.forEach(function (key) {
      check(/^#[0-9a-f]{6}$/i.test(d.palette[key]), "palette colour '" + key + "' is " +
        JSON.stringify(d.palette[key]) + ", not #rrggbb");
    });
    if (d.terrain !== null && d.terrain !== undefined) {
      var t = d.terrain;
      check(typeof t === "object" && Array.isArray(t.X) && t.X.length >= 2, "'terrain' needs at least two samples 'X'");
      ["X", "h", "ground_x", "ground_y"].forEach(function (key) { checkSeries("terrain", key, t[key], t.X.length, 0); });
      for (var k = 1; k < t.X.length; k++) {
        check(t.X[k] > t.X[k - 1] && t.ground_x[k] >= t.ground_x[k - 1], "terrain: X[" + k + "] is not increasing");
      }
    }
    check(Array.isArray(d.controllers) && d.controllers.length >= 1, "'controllers' is missing or empty");
    var longest = 0;
    d.controllers.forEach(function (c, i) {
      check(c && typeof c === "object", "controller #" + (i + 1) + " is not an object");
      var owner = "controller #" + (i + 1) + (typeof c.name === "string" ? " (" + JSON.stringify(c.name) + ")" : "");
      check(typeof c.name === "string", owner + ": 'name' is not text");
      check(/^#[0-9a-f]{6}$/i.test(c.color), owner + ": 'color' is " + JSON.stringify(c.color) + ", not #rrggbb");
      checkSeries(owner, "x", c.x, null, d.dt);
      var n = c.x.length;
      check(n >= 1 && n <= d.frames, owner + ": 'x' has " + n + " values; the episode has " + d.frames + " frames");
      longest = Math.max(longest, n);
      checkSeries(owner, "theta", c.theta, n, d.dt);
      checkSeries(owner, "phi", c.phi, n, d.dt);
      checkSeries(owner, "torque_mNm", c.torque_mNm, n, d.dt);
      checkSeries(owner, "circulations", c.circulations, n, d.dt, true);
      if (d.terrain) { checkSeries(owner, "X", c.X, n, d.dt); }
      check(Array.isArray(c.passes), owner + ": 'passes' is not a list");
      c.passes.forEach(function (p, k) {
        check(Array.isArray(p) && p.length === 2 && isWhole(p[0]) && isWhole(p[1]) && p[0] >= 0 && p[0] < n &&
          (k === 0 || p[0] > c.passes[k - 1][0]), owner + ": passes[" + k + "] is " + JSON.stringify(p) +
          ", not [frame, count] in order");
      });
      if (c.end !== null && c.end !== undefined) {
        check(typeof c.end === "object" && isWhole(c.end.frame) && c.end.frame >= 0 && c.end.frame < n &&
          typeof c.end.reason === "string", owner + ": 'end' is " + JSON.stringify(c.end) + ", not {frame, reason}");
      } else {
        c.end = null;
      }
    });
    check(longest === d.frames, "'frames' is " + d.frames + " but the longest controller has " + longest);
    return d;
  }


  return checkData;
}());
