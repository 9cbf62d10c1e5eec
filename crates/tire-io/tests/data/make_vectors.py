#!/usr/bin/env python3
"""Independent oracle for the tire-io frame protocol v1, layouts 1 and 2 (docs/protocol.md).

Written from the protocol document alone (struct packing, a bitwise CRC-32C and a textbook
COBS encoder), without looking at the Rust encoder, so the Rust tests compare two
implementations. Writes vectors.json next to this file. Run: python3 make_vectors.py
"""
import json
import os
import struct


def crc32c(data: bytes) -> int:
    crc = 0xFFFFFFFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0x82F63B78 if crc & 1 else crc >> 1
    return crc ^ 0xFFFFFFFF


def cobs_encode(data: bytes) -> bytes:
    out = bytearray()
    block = bytearray()
    for b in data:
        if b == 0:
            out.append(len(block) + 1)
            out += block
            block.clear()
        else:
            block.append(b)
            if len(block) == 254:
                out.append(255)
                out += block
                block.clear()
    out.append(len(block) + 1)
    out += block
    return bytes(out)


def pack_layout1(sample):
    return struct.pack("<hhhh", *sample)


def pack_layout2(sample):
    # (radial count, strain in µε): two 12-bit two's-complement fields of one 24-bit
    # little-endian word, radial in bits 0-11, strain in bits 12-23.
    radial, strain = sample
    assert -2048 <= radial <= 2047 and -2048 <= strain <= 2047
    word = (radial & 0xFFF) | ((strain & 0xFFF) << 12)
    return struct.pack("<I", word)[:3]


def frame(node_id, wheel, flags, sequence, rate_hz, first_sample, samples, data_id=1):
    header = struct.pack("<BBHBBHHIBB", 1, data_id, node_id, wheel, flags, sequence, rate_hz,
                         first_sample, len(samples), 0)
    assert len(header) == 16
    pack = {1: pack_layout1, 2: pack_layout2}[data_id]
    body = header + b"".join(pack(s) for s in samples)
    raw = body + struct.pack("<I", crc32c(body))
    wire = cobs_encode(raw) + b"\x00"
    return raw, wire


assert crc32c(b"123456789") == 0xE3069283

vectors = []


def add(name, node_id, wheel, flags, sequence, rate_hz, first_sample, samples, data_id=1):
    raw, wire = frame(node_id, wheel, flags, sequence, rate_hz, first_sample, samples, data_id)
    assert len(wire) <= 244
    vectors.append({
        "name": name, "data_id": data_id,
        "node_id": node_id, "wheel": wheel, "flags": flags, "sequence": sequence,
        "sample_rate_hz": rate_hz, "first_sample": first_sample,
        "samples": [list(s) for s in samples],
        "crc32c": crc32c(raw[:-4]),
        "raw_hex": raw.hex(), "wire_hex": wire.hex(),
    })


# 1. The first frame of a node (STREAM_START = 0x04): one sample, 120 µε (240 counts).
add("first_frame_one_sample", 0x1234, 0, 0x04, 0, 8000, 0, [(1, -2, 255, 240)])
# 2. A full 27-sample frame, rear right, sequence and sample counter about to wrap; the z axis
#    clips at -2000 counts once, so ACCEL_SATURATED (0x01) is set.
full = [(i - 13, 3 * i, 250 + 7 * i if i != 20 else -2000, -50 * i) for i in range(27)]
add("full_frame_wrapping_counters", 0xBEEF, 3, 0x01, 0xFFFF, 8000, 0xFFFFFFF0, full)
# 3. Mostly zero bytes (a sensor at rest): exercises COBS code bytes for runs of zeros.
add("zeros_at_rest", 0, 1, 0x00, 2, 8000, 54, [(0, 0, 0, 0)] * 5)
# 4. Strain clipped at the i16 limits (STRAIN_CLIPPED = 0x02), other rate, wheel 2.
add("strain_clipped", 7, 2, 0x02, 9, 4000, 1000, [(0, 0, 40, 32767), (0, 0, 41, -32768)])
# Layout 2 (data_id 0x02): samples are (radial count, strain in µε).
# 5. First frame of a node, one sample: radial 255 counts, strain 120 µε.
add("layout2_first_frame_one_sample", 0x1234, 0, 0x04, 0, 8000, 0, [(255, 120)], data_id=2)
# 6. A full 74-sample frame (244 bytes on the wire), counters about to wrap, radial clipping
#    at -2000 once (ACCEL_SATURATED).
full2 = [(250 + 7 * i if i != 20 else -2000, 300 - 25 * i) for i in range(74)]
add("layout2_full_frame_wrapping_counters", 0xBEEF, 3, 0x01, 0xFFFF, 8000, 0xFFFFFFF0, full2,
    data_id=2)
assert len(frame(0xBEEF, 3, 0x01, 0xFFFF, 8000, 0xFFFFFFF0, full2, 2)[1]) == 244
# 7. Sign extension and the 12-bit limits: radial 2047 saturates (ACCEL_SATURATED), strain at
#    -2048 and 2047 µε is clipped (STRAIN_CLIPPED).
add("layout2_field_limits", 7, 2, 0x03, 9, 4000, 1000,
    [(-1, -1), (2047, 2047), (-2048, -2048), (0, 0)], data_id=2)

here = os.path.dirname(os.path.abspath(__file__))
with open(os.path.join(here, "vectors.json"), "w") as f:
    json.dump({"protocol_version": 1, "crc32c_check_123456789": 0xE3069283,
               "vectors": vectors}, f, indent=1)
    f.write("\n")
print(f"wrote {len(vectors)} vectors")
