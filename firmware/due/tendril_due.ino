// tendril_due.ino - the Arduino sketch: copy firmware/core/*, firmware/due/* (not arduino_api.h's
// fallback: compile with -DTENDRIL_HAVE_ARDUINO) and your exported schedule.h into one sketch
// folder named tendril_due (firmware/README.md, "Flashing a Due"). Serial: 115200 baud, 8N1.
extern "C" {
#include "tendril_due.h"
#include <stddef.h>
#include <stdint.h>
size_t tendril_serial_read(uint8_t *buf, size_t cap);
size_t tendril_serial_write(const uint8_t *buf, size_t len);
}

extern "C" size_t tendril_serial_read(uint8_t *buf, size_t cap) {
  size_t n = 0;
  while (n < cap && Serial.available() > 0) buf[n++] = (uint8_t)Serial.read();
  return n;
}

extern "C" size_t tendril_serial_write(const uint8_t *buf, size_t len) {
  size_t room = (size_t)Serial.availableForWrite();
  return Serial.write(buf, len < room ? len : room);
}

void setup() {
  Serial.begin(115200);
  tendril_setup();
}

void loop() {
  tendril_loop();
}
