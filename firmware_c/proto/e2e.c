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
    /* unsigned arithmetic and two plain loops: no byte truncation or skip test per step */
    const unsigned char *t = e2e_crc8_table;
    unsigned reg = t[(E2E_CRC8_INIT ^ id) & 0xffu];
    reg = t[reg ^ ((id >> 8) & 0xffu)];
    for (unsigned i = 0; i < crc_byte && i < 8u; i++) {
        reg = t[reg ^ data[i]];
    }
    for (unsigned i = crc_byte + 1u; i < 8u; i++) {
        reg = t[reg ^ data[i]];
    }
    return (uint8_t)(reg ^ E2E_CRC8_XOROUT);
}
