#!/usr/bin/env python3
"""Writes the RTDE seed corpora (corpus/rtde_client, corpus/rtde_server) and the
modbus seeds: the golden packets of tests/arm/test_rtde_protocol.cpp, chained
into sessions. Run from anywhere; it rewrites the seed files next to it."""
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))


def pkt(t, payload=b""):
    return struct.pack(">HB", len(payload) + 3, ord(t)) + payload


def text_v2(msg, src, level):
    return pkt("M", bytes([len(msg)]) + msg + bytes([len(src)]) + src + bytes([level]))


def write(folder, name, data):
    os.makedirs(os.path.join(HERE, folder), exist_ok=True)
    with open(os.path.join(HERE, folder, name), "wb") as f:
        f.write(data)


# ---- client side: byte 0 = (cut << 1) | (version == 2) ----
all_types = (struct.pack(">d", 1.5) + struct.pack(">6d", 0.1, -0.4, 0.3, 3.14, 0, 0) + struct.pack(">i", -7)
             + struct.pack(">I", 7) + struct.pack(">Q", 1 << 40) + b"\x01" + b"\x05" + struct.pack(">3d", 1, 2, 3)
             + struct.pack(">6i", 1, -2, 3, -4, 5, -6) + struct.pack(">6I", 1, 2, 3, 4, 5, 6))
v2_session = (pkt("V", b"\x01") + pkt("v", struct.pack(">4I", 5, 15, 0, 1234))
              + text_v2(b"hello", b"softpick-sim", 3)
              + pkt("U", b"\x01" + all_types)
              + pkt("O", b"\x02DOUBLE,VECTOR6D,INT32,BOOL")
              + pkt("I", b"\x03INT32,DOUBLE,IN_USE,NOT_FOUND")
              + pkt("S", b"\x01")
              + pkt("U", b"\x02" + struct.pack(">d6di", 12.5, 0.1, 0.2, 0.3, 0, 3.1, 0, 3) + b"\x00")
              + pkt("P", b"\x01"))
write("rtde_client", "v2_session", bytes([(10 << 1) | 1]) + v2_session)
v1_session = (pkt("V", b"\x01") + pkt("M", b"\x02warning text") + pkt("O", b"DOUBLE,UINT64")
              + pkt("U", struct.pack(">dQ", 2.0, 99)) + pkt("S", b"\x01"))
write("rtde_client", "v1_session", bytes([0]) + v1_session)
write("rtde_client", "v2_all_types", bytes([1]) + pkt("U", b"\x01" + all_types))
write("rtde_client", "refusals", bytes([1]) + pkt("O", b"\x00NOT_FOUND,DOUBLE") + pkt("V", b"\x00")
      + pkt("S", b"\x00") + text_v2(b"no", b"x", 0))

# ---- server side (the client's requests) ----
names_out = b"timestamp,actual_TCP_pose,actual_q,robot_mode,safety_mode,runtime_state,output_int_register_24"
names_in = b"input_int_register_24,input_int_register_25,input_double_register_24,input_bit_register_64"
server_v2 = (pkt("V", b"\x00\x02") + pkt("v") + pkt("O", struct.pack(">d", 500.0) + names_out)
             + pkt("I", names_in) + pkt("S")
             + pkt("U", b"\x02" + struct.pack(">iid", 1, 2, 0.25) + b"\x01")
             + text_v2(b"client says hi", b"softpick", 3) + pkt("P"))
write("rtde_server", "v2_session", server_v2)
server_v1 = (pkt("M", b"\x03v1 text") + pkt("O", b"timestamp,actual_TCP_pose") + pkt("I", b"input_double_register_30")
             + pkt("S") + pkt("U", b"\x02" + struct.pack(">d", 0.5)))
write("rtde_server", "v1_session", server_v1)
write("rtde_server", "bad_names", pkt("V", b"\x00\x02") + pkt("O", struct.pack(">d", -1.0) + b"nope,,timestamp")
      + pkt("I", b"input_int_register_24,input_int_register_24") + pkt("U", b"\x07"))

# ---- modbus: status 256..266, joints 270..325, TCP 400..405, contract 160..164, command 131..142 ----
status = [5, 15, 7, 0, 1, 0, 0, 0, 0, 0, 1]
joints = [0] * 56
for i, (a, r) in enumerate([(0, 0), (4712, 65535), (1571, 0), (6283, 65535), (100, 1), (3141, 0)]):
    joints[i] = a
    joints[50 + i] = r
tcp = [1234, (-4012) & 0xFFFF, 350, 3141, 0, (-1571) & 0xFFFF]
contract = [42, 2, 4, 0, 1]
command = []
for v in [123456, -401200, 35000, 3141593, 0, -1570796]:
    u = v & 0xFFFFFFFF
    command += [u >> 16, u & 0xFFFF]
write("modbus", "running", struct.pack(">%dH" % (len(status) + 56 + 6 + 5 + 12), *(status + joints + tcp + contract + command)))
write("modbus", "protective_stop", struct.pack(">11H", 5, 15, 7, 0, 1, 1, 0, 0, 0, 0, 3))
