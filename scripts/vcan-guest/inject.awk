# Reads candump -L lines; for the last FD sensor frame (ID 170) prints two frames for cansend:
#   stale <frame with counter - AGE and a valid CRC>
#   corrupt <frame with payload byte 5 flipped, CRC unchanged>
function hexval(h,   i, v) {
  v = 0
  for (i = 1; i <= length(h); i++) v = v * 16 + index("0123456789ABCDEF", substr(h, i, 1)) - 1
  return v
}
function crc8(n,   crc, i, b) {   # CRC-8 SAE J1850 over buf[0..n-1]
  crc = 255
  for (i = 0; i < n; i++) {
    crc = xor(crc, buf[i])
    for (b = 0; b < 8; b++) crc = and(crc, 128) ? and(xor(lshift(crc, 1), 29), 255) : and(lshift(crc, 1), 255)
  }
  return xor(crc, 255)
}
$3 ~ /^170##/ { last = $3 }
END {
  if (last == "") exit 1
  head = substr(last, 1, 6); hex = substr(last, 7); n = length(hex) / 2
  for (i = 0; i < n; i++) d[i] = hexval(substr(hex, 2 * i + 1, 2))
  # stale: an older counter, CRC recomputed over [id_lo, id_hi, data[1..]]
  s1 = d[1]; d[1] = (d[1] - AGE + 256) % 256
  buf[0] = 112; buf[1] = 1
  for (i = 1; i < n; i++) buf[i + 1] = d[i]
  d0 = d[0]; d[0] = crc8(n + 1)
  out = head; for (i = 0; i < n; i++) out = out sprintf("%02X", d[i])
  print "stale " out
  d[0] = d0; d[1] = s1; d[5] = xor(d[5], 128)
  out = head; for (i = 0; i < n; i++) out = out sprintf("%02X", d[i])
  print "corrupt " out
  # self-check: the CRC of the unmodified frame recomputed here must match its byte 0
  for (i = 0; i < n; i++) d[i] = hexval(substr(hex, 2 * i + 1, 2))
  buf[0] = 112; buf[1] = 1; for (i = 1; i < n; i++) buf[i + 1] = d[i]
  if (crc8(n + 1) != d[0]) { print "crc-mismatch"; exit 2 }
}
