function __tdcac_cmd(b64) {
  try {
    var s = atob(b64), n = s.length, a = new Uint8Array(n);
    for (var i = 0; i < n; i++) a[i] = s.charCodeAt(i);
    viewer.handle_command_bytearray(a);
  } catch (e) { console.error("tdcac_arm: a meshcat scene command failed", e); }
}
