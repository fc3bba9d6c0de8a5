#!/usr/bin/env bash
# size_check.sh ELF UNRESOLVED_LIST - the Cortex-M3 image's size report against the Arduino
# Due's SAM3X8E (512 KB flash, 96 KB RAM), and the check that the only symbols left for the
# Arduino core are those firmware/due/arduino_api.h declares. Sizes in bytes.
set -euo pipefail
elf=$1; unresolved=$2
read -r text data bss _ < <(arm-none-eabi-size "$elf" | tail -1)
flash=$((text + data)); ram=$((data + bss))
FLASH_MAX=$((512 * 1024)); RAM_MAX=$((96 * 1024))
printf 'Cortex-M3 image %s (core + Due adapter + schedule; without the Arduino core itself)\n' "$elf"
printf '  flash: %d bytes (text %d + data %d) of %d (%.1f %%)\n' "$flash" "$text" "$data" "$FLASH_MAX" \
  "$(awk "BEGIN { print 100 * $flash / $FLASH_MAX }")"
printf '  RAM:   %d bytes (data %d + bss %d, 4096 of it stack) of %d (%.1f %%)\n' "$ram" "$data" "$bss" "$RAM_MAX" \
  "$(awk "BEGIN { print 100 * $ram / $RAM_MAX }")"
allowed="analogRead analogReadResolution analogWrite analogWriteResolution attachInterrupt digitalRead digitalWrite micros pinMode tendril_serial_read tendril_serial_write"
for sym in $(cat "$unresolved"); do
  case " $allowed " in *" $sym "*) ;; *) echo "size_check: $sym is unresolved and is not an Arduino function"; exit 1;; esac
done
printf '  left to the Arduino core and the sketch: %s\n' "$(tr '\n' ' ' < "$unresolved")"
[ "$flash" -le "$FLASH_MAX" ] || { echo "size_check: flash over the Due's 512 KB"; exit 1; }
[ "$ram" -le "$RAM_MAX" ] || { echo "size_check: RAM over the Due's 96 KB"; exit 1; }
echo "  fits the Due"
