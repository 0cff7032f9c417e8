// The few Arduino APIs smaexp_rig.ino uses, on a POSIX host, for tests/test_rig_firmware.py:
// Serial is stdin/stdout (a pty in the test), analogWrite reports the drive on stderr,
// analogRead returns fixed counts, millis/micros come from the monotonic clock.
#pragma once
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <poll.h>
#include <time.h>
#include <unistd.h>

class __FlashStringHelper;
#define PROGMEM
#define F(s) (reinterpret_cast<const __FlashStringHelper *>(s))
#define A0 14
#define A1 15
#define A2 16
#define OUTPUT 1

inline uint64_t mock_us() {
  static uint64_t start = 0;
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  uint64_t now = (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
  if (start == 0) start = now;
  return now - start;
}
// 32 bits, as on an AVR (unsigned long is 64 bits here)
inline unsigned long micros() { return (uint32_t)mock_us(); }
inline unsigned long millis() { return (uint32_t)(mock_us() / 1000u); }
inline void pinMode(uint8_t, uint8_t) {}
inline void analogWrite(uint8_t, int value) { fprintf(stderr, "drive %d\n", value); fflush(stderr); }
inline int analogRead(uint8_t pin) { return pin == A0 ? 614 : pin == A1 ? 61 : 100; }

class Print {
 public:
  virtual size_t write(uint8_t) = 0;
  virtual ~Print() {}
  size_t text(const char *s) { size_t n = 0; while (*s) n += write((uint8_t)*s++); return n; }
  size_t print(const char *s) { return text(s); }
  size_t print(const __FlashStringHelper *s) { return text(reinterpret_cast<const char *>(s)); }
  size_t print(char c) { return write((uint8_t)c); }
  size_t print(unsigned char v) { return print((unsigned long)v); }
  size_t print(unsigned int v) { return print((unsigned long)v); }
  size_t print(int v) { return print((long)v); }
  size_t print(long v) { char b[24]; snprintf(b, sizeof b, "%ld", v); return text(b); }
  size_t print(unsigned long v) { char b[24]; snprintf(b, sizeof b, "%lu", v); return text(b); }
  size_t print(double v, int digits = 2) {  // as Arduino's Print::printFloat
    if (std::isnan(v)) return text("nan");
    if (std::isinf(v)) return text("inf");
    if (v > 4294967040.0 || v < -4294967040.0) return text("ovf");
    char b[48]; snprintf(b, sizeof b, "%.*f", digits, v); return text(b);
  }
};

class MockSerial {
 public:
  void begin(long) {}
  int available() {
    pollfd p = {0, POLLIN, 0};
    if (poll(&p, 1, 0) <= 0) return 0;
    if (p.revents & (POLLHUP | POLLERR)) exit(0);  // the test closed the port
    return 1;
  }
  int read() {
    unsigned char c;
    if (::read(0, &c, 1) != 1) exit(0);
    return c;
  }
  size_t write(uint8_t c) { return ::write(1, &c, 1) == 1 ? 1 : 0; }
};
inline MockSerial Serial;
