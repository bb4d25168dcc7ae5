#!/usr/bin/env python3
"""Writes the ULog seed files of fuzz_ulog_reader into tests/data/ulog/ (run from the project root).

Small logs written from the ULog file-format description: two sensor_mag instances with a
vehicle_magnetometer, parameters, log strings, a sync and a dropout; a sensor_combined log with
relative time stamps; the same cut inside a message; and the first 64 KiB (the fuzzer's -max_len) of the real bench log
tests/data/px4/sample_log_small_mag.ulg (a log cut short).
"""
import struct

OUT = "tests/data/ulog/"


def header(start_us=1_000_000):
    return b"ULog\x01\x12\x35\x01" + struct.pack("<Q", start_us)


def msg(t, body):
    return struct.pack("<HB", len(body), ord(t)) + body


def flag_bits():
    return msg("B", bytes(16) + bytes(24))


def param(name, value):
    key = b"float " + name.encode()
    return msg("P", bytes([len(key)]) + key + struct.pack("<f", value))


def add(multi_id, msg_id, name):
    return msg("A", struct.pack("<BH", multi_id, msg_id) + name.encode())


def data(msg_id, payload):
    return msg("D", struct.pack("<H", msg_id) + payload)


MAG = (b"sensor_mag:uint64_t timestamp;uint64_t timestamp_sample;uint32_t device_id;float x;"
       b"float y;float z;float temperature;uint8_t[4] _padding0;")
VM = b"vehicle_magnetometer:uint64_t timestamp;uint64_t timestamp_sample;float[3] magnetometer_ga;"
SC = (b"sensor_combined:uint64_t timestamp;float[3] gyro_rad;uint32_t gyro_integral_dt;"
      b"int32_t accelerometer_timestamp_relative;float[3] accelerometer_m_s2;"
      b"uint32_t accelerometer_integral_dt;int32_t magnetometer_timestamp_relative;"
      b"float[3] magnetometer_ga;")


def two_instances():
    b = header() + flag_bits() + msg("F", MAG) + msg("F", VM)
    b += msg("I", bytes([16]) + b"char[5] sys_name" + b"PX4xx")
    b += param("CAL_MAG0_XOFF", 0.125) + param("CAL_MAG0_YOFF", -0.25) + param("CAL_MAG0_ZOFF", 0.5)
    b += add(0, 3, "sensor_mag") + add(1, 4, "sensor_mag") + add(0, 5, "vehicle_magnetometer")
    for i in range(6):
        t = 1_100_000 + 10_000 * i
        b += data(3, struct.pack("<QQI4f", t + 5, t, 0x12345, 0.1 * i, 0.2, -0.3, 25.0))
        b += data(4, struct.pack("<QQI4f", t + 7, t + 2, 0x12346, 1.0, 2.0 * i, 3.0, 25.0))
        b += data(5, struct.pack("<QQ3f", t + 9, t, 0.4, 0.5, 0.6 + i))
        if i == 2:
            b += msg("L", b"6" + struct.pack("<Q", t) + b"[logger] hello")
            b += msg("S", bytes([0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12]))
            b += msg("O", struct.pack("<H", 40))
    return b


def sensor_combined():
    b = header(0) + msg("F", SC) + param("CAL_MAG0_XOFF", 0.03) + add(0, 9, "sensor_combined")
    for i in range(8):
        rel = 0x7FFFFFFF if i % 3 == 2 else -300
        b += data(9, struct.pack("<Q3fIi3fIi3f", 1000 * (i + 1), 0.01, 0.02, 0.03, 4000, -5, 0.5,
                                 -0.25, -9.75, 4000, rel, 0.1 * i, 0.25, 0.5))
    return b


def main():
    logs = {"two_instances.ulg": two_instances(), "sensor_combined.ulg": sensor_combined()}
    logs["cut_inside_a_message.ulg"] = logs["two_instances.ulg"][:-7]
    with open("tests/data/px4/sample_log_small_mag.ulg", "rb") as f:
        logs["small_log_head.ulg"] = f.read(65536)
    for name, b in logs.items():
        with open(OUT + name, "wb") as f:
            f.write(b)
        print(f"{OUT}{name}: {len(b)} bytes")


if __name__ == "__main__":
    main()
