"""How much flash a flash (non-streamed) schedule.h's row arrays take, against a flash budget:
the rows (u32 t_ms + 9 x i32 counts = 40 bytes a row) and, for a statics plan, the per-row
tension bands (2 x 9 float32 = 72 bytes a row). A streamed header has none of these; its
block table is 8 bytes per STREAM_BLOCK_ROWS rows. Bytes.
"""

from __future__ import annotations

from planner.core.schedule import STREAM_BLOCK_ROWS

#: the Due's flash (SAM3X8E, 512 KB) less 64 KB kept for the code and the Arduino core: the
#: default budget for a schedule's row arrays. The firmware image without rows is ~11 KB
#: (firmware/README.md, size report), so 64 KB is a margin, not a measurement.
DUE_FLASH_BYTES = 512 * 1024
DEFAULT_ROW_BUDGET_BYTES = DUE_FLASH_BYTES - 64 * 1024
ROW_BYTES = 4 + 9 * 4
ROW_BAND_BYTES = 2 * 9 * 4
BLOCK_ENTRY_BYTES = 8


def row_table_bytes(steps: int, row_bands: bool) -> int:
    """Bytes of a flash header's row arrays (times, counts, and per-row bands when present)."""
    return steps * (ROW_BYTES + (ROW_BAND_BYTES if row_bands else 0))


def block_table_bytes(steps: int) -> int:
    """Bytes of a streamed header's block table (first-row time and CRC-32 per block)."""
    return -(-steps // STREAM_BLOCK_ROWS) * BLOCK_ENTRY_BYTES
