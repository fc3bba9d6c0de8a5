/* arduino_api.h - the Arduino functions the Due adapter calls, as the Arduino SAM core
 * declares them (wiring_digital.h, wiring_analog.h, wiring.h, WInterrupts.h; C linkage).
 * DECLARATIONS ONLY: with the real Arduino Due core the sketch includes Arduino.h instead
 * (TENDRIL_HAVE_ARDUINO), and this file is used only to compile the adapter where that core
 * is not installed (this repository's CI). Units: pins and levels as the Arduino API. */
#ifndef FW_ARDUINO_API_H
#define FW_ARDUINO_API_H
#include <stddef.h>
#include <stdint.h>

#ifdef TENDRIL_HAVE_ARDUINO
#include <Arduino.h>
#else
#define INPUT 0x0
#define OUTPUT 0x1
#define INPUT_PULLUP 0x2
#define LOW 0x0
#define HIGH 0x1
#define CHANGE 2
void pinMode(uint32_t pin, uint32_t mode);
void digitalWrite(uint32_t pin, uint32_t value);
int digitalRead(uint32_t pin);
void analogWrite(uint32_t pin, uint32_t value);
uint32_t analogRead(uint32_t pin);
void analogWriteResolution(int res);
void analogReadResolution(int res);
uint32_t micros(void);
void attachInterrupt(uint32_t pin, void (*callback)(void), uint32_t mode);
#endif

/* the serial port, written in the sketch (tendril_due.ino) around Serial: C++ objects have no C API */
size_t tendril_serial_read(uint8_t *buf, size_t cap);
size_t tendril_serial_write(const uint8_t *buf, size_t len);
#endif
