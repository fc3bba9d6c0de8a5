/* The report's 3-D animation: play / pause / time slider and the view buttons.
 *
 * The figure has one trace per animated element (backbone, tip trace so far, tip); a frame is
 * shown by one Plotly.restyle of those three traces with the frame's arrays (no plotly frames).
 * Positions are in the world frame (m), times in s. State for tests and benchmarks is on
 * window.tendrilReport: frame (index shown), playing, shown (frames drawn), times (ms,
 * performance.now() when each frame had been drawn), readyMs (page ready, ms after navigation).
 */
(function () {
  "use strict";
  var spec = JSON.parse(document.getElementById("tendril-spec").textContent);
  var gd = document.getElementById(spec.div);
  var anim = spec.animation;
  var nFrames = anim ? anim.t.length : 0;
  var state = {frame: 0, playing: false, shown: 0, times: [], ready: false, readyMs: null,
               view: "workspace", frames: nFrames};
  var target = 0, rendering = false, playTimer = null;
  window.tendrilReport = state;

  function el(id) { return document.getElementById(id); }

  function trail(k) {  // tip positions 0, s, 2s, ..., k (s = anim.stride)
    var x = [], y = [], z = [], tip = anim.tip;
    for (var j = 0; j < k; j += anim.stride) { x.push(tip.x[j]); y.push(tip.y[j]); z.push(tip.z[j]); }
    x.push(tip.x[k]); y.push(tip.y[k]); z.push(tip.z[k]);
    return {x: x, y: y, z: z};
  }

  function frameData(i) {
    var k = anim.knots[i], b = anim.backbone[i], tr = trail(k), tip = anim.tip;
    return {x: [b.x, tr.x, [tip.x[k]]], y: [b.y, tr.y, [tip.y[k]]], z: [b.z, tr.z, [tip.z[k]]]};
  }

  function label(i) {
    el("tendril-slider").value = String(i);
    el("tendril-time").textContent = "t = " + anim.t[i].toFixed(2) + " s";
  }

  function render() {  // draw frame `target` (one restyle at a time; the latest request wins)
    if (rendering) { return; }
    var i = target, t0 = performance.now();
    rendering = true;
    label(i);
    Plotly.restyle(gd, frameData(i), anim.traces).then(function () {
      requestAnimationFrame(function () {
        rendering = false;
        state.frame = i;
        state.shown += 1;
        state.times.push(performance.now());
        if (target !== i) { render(); return; }
        if (state.playing) {
          var wait = Math.max(0, anim.frame_ms - (performance.now() - t0));
          playTimer = setTimeout(advance, wait);
        }
      });
    });
  }

  function advance() {
    playTimer = null;
    if (!state.playing) { return; }
    if (state.frame + 1 >= nFrames) { pause(); return; }
    target = state.frame + 1;
    render();
  }

  function play() {
    if (state.playing || !nFrames) { return; }
    state.playing = true;
    if (state.frame + 1 >= nFrames) { target = 0; render(); } else { advance(); }
  }

  function pause() {
    state.playing = false;
    if (playTimer !== null) { clearTimeout(playTimer); playTimer = null; }
  }

  function seek(i) {
    pause();
    target = i;
    render();
  }

  function tracesMeta(meta) {
    var out = [];
    gd.data.forEach(function (tr, i) { if (tr.meta === meta) { out.push(i); } });
    return out;
  }

  function setView(name) {  // the camera box of a view button; the near scene in the default view only
    var v = spec.views[name], near = tracesMeta("scene-near"), all = tracesMeta("scene-all");
    state.view = name;
    var show = name === "workspace";
    if (near.length) { Plotly.restyle(gd, {visible: show}, near); }
    if (all.length) { Plotly.restyle(gd, {visible: !show}, all); }
    Plotly.relayout(gd, {"scene.xaxis.range": v.x, "scene.yaxis.range": v.y, "scene.zaxis.range": v.z,
                         "scene.aspectratio": v.aspect});
    Object.keys(spec.views).forEach(function (n) {
      el("tendril-view-" + n).classList.toggle("active", n === name);
    });
  }

  // Pause (or a new seek) can interrupt plotly's promise with no reason: not an error.
  window.addEventListener("unhandledrejection", function (e) { if (e.reason === undefined) { e.preventDefault(); } });

  Plotly.newPlot(gd, spec.data, spec.layout, spec.config).then(function () {
    Object.keys(spec.views).forEach(function (n) {
      el("tendril-view-" + n).addEventListener("click", function () { setView(n); });
    });
    if (nFrames) {
      el("tendril-play").addEventListener("click", play);
      el("tendril-pause").addEventListener("click", pause);
      el("tendril-slider").addEventListener("input", function (e) { seek(parseInt(e.target.value, 10)); });
      label(0);
    }
    requestAnimationFrame(function () { state.ready = true; state.readyMs = performance.now(); });
  });
})();
