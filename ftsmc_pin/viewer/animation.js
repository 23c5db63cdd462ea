// The player of an ftsmc_pin animation page (ftsmc_pin/viewer/page.py writes the page).
//
// The page defines, before this script:
//   viewer         a MeshCat.Viewer on the element #meshcat-pane;
//   ftsmcBlobs     base64 strings, each a gzip-compressed byte blob;
//   ftsmcCommands  one list per scene command of [blob, offset, length] pieces whose
//                  concatenation is that command's msgpack bytes;
//   ftsmcT0        the run's time at the animation's first frame [s], or null for no readout.
//
// It inflates the blobs with the browser's DecompressionStream, applies the commands in
// order (a command that throws does not stop the others), seeks to #t=<seconds> if the URL
// asks for it (the run's time when a readout is shown), keeps the time readout
// #ftsmc-time up to date, and reports on <body data-ftsmc>: "ready", or "error" with the
// error shown on the page. window.ftsmcReady becomes true once loaded.

window.ftsmcReady = false;

function ftsmcClock() {
  var div = document.getElementById("ftsmc-time"), t = 0;
  viewer.animator.actions.forEach(function (a) { t = Math.max(t, a.time); });
  var text = "t = " + (ftsmcT0 + t).toFixed(2) + " s";
  if (div.textContent !== text) div.textContent = text;
}

function ftsmcTick() { ftsmcClock(); requestAnimationFrame(ftsmcTick); }

function ftsmcBytes(s) {
  var b = atob(s), a = new Uint8Array(b.length);
  for (var i = 0; i < b.length; i++) a[i] = b.charCodeAt(i);
  return a;
}

function ftsmcInflate(s) {
  var stream = new Blob([ftsmcBytes(s)]).stream()
    .pipeThrough(new DecompressionStream("gzip"));
  return new Response(stream).arrayBuffer().then(function (b) {
    return new Uint8Array(b); });
}

function ftsmcLoad(blobs) {
  var failed = [];
  ftsmcCommands.forEach(function (refs, k) {
    var n = 0, at = 0;
    refs.forEach(function (r) { n += r[2]; });
    var a = new Uint8Array(n);
    refs.forEach(function (r) {
      a.set(blobs[r[0]].subarray(r[1], r[1] + r[2]), at); at += r[2]; });
    try { viewer.handle_command_bytearray(a); }
    catch (e) { failed.push("command " + k + ": " + e); }
  });
  if (failed.length > 0) {
    ftsmcFail(failed.length + " scene command(s) failed, e.g. " + failed[0]);
  }
  var ftsmcSeek = /[#?&]t=([0-9.eE+-]+)/.exec(location.hash || location.search);
  if (ftsmcSeek && viewer.animator.actions.length > 0) {
    viewer.animator.pause();
    viewer.animator.seek(parseFloat(ftsmcSeek[1]) - (ftsmcT0 === null ? 0 : ftsmcT0));
  }
  if (ftsmcT0 !== null) { ftsmcClock(); ftsmcTick(); }
  window.ftsmcReady = true;
  if (!document.body.dataset.ftsmc) document.body.dataset.ftsmc = "ready";
}

function ftsmcFail(message) {
  var div = document.createElement("div");
  div.id = "ftsmc-error"; div.textContent = message;
  document.body.appendChild(div); document.body.dataset.ftsmc = "error";
}

if (typeof DecompressionStream === "undefined") {
  ftsmcFail("This animation needs a browser with DecompressionStream "
    + "(Chrome/Edge 80+, Firefox 113+, Safari 16.4+).");
} else {
  Promise.all(ftsmcBlobs.map(ftsmcInflate)).then(ftsmcLoad).catch(function (e) {
    ftsmcFail("Cannot load the animation: " + e); });
}
