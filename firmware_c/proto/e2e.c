#include "e2e.h"

/* Table-driven: a tick checks one SENSOR and protects one ACTUATION, so the bitwise
 * form's 8 steps a byte would cost a Cortex-M4 several hundred cycles per tick. */
static uint8_t step(uint8_t reg, uint8_t b)
{
    return (uint8_t)e2e_crc8_table[(uint8_t)(reg ^ b)];
}

uint8_t e2e_crc8(const uint8_t *data, size_t len)
{
    uint8_t reg = E2E_CRC8_INIT;
    for (size_t i = 0; i < len; i++) {
        reg = step(reg, data[i]);
    }
    return (uint8_t)(reg ^ E2E_CRC8_XOROUT);
}

uint8_t e2e_frame_crc(uint32_t id, const uint8_t data[8], unsigned crc_byte)
{
    uint8_t reg = step(E2E_CRC8_INIT, (uint8_t)(id & 0xffu));
    reg = step(reg, (uint8_t)((id >> 8) & 0xffu));
    for (unsigned i = 0; i < 8u; i++) {
        if (i != crc_byte) {
            reg = step(reg, data[i]);
        }
    }
    return (uint8_t)(reg ^ E2E_CRC8_XOROUT);
}
