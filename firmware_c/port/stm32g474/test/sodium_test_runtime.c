/*
 * forcehil port/stm32g474 target tests only: the two pieces of libsodium's runtime the
 * host tests call and the target build does not compile. sodium_init() probes CPU
 * features and seeds the OS RNG, neither of which exists here; randombytes_buf() is a
 * deterministic generator (xorshift), enough to make test keys and seeds, never a source
 * of secrets. The images use the part's RNG (board_boot.c) and need neither.
 */
#include <stddef.h>
#include <stdint.h>

int sodium_init(void);
void randombytes_buf(void *buf, size_t size);

static uint64_t g_state = 0x9E3779B97F4A7C15ull;

int sodium_init(void)
{
    return 0;
}

void randombytes_buf(void *buf, size_t size)
{
    uint8_t *p = buf;
    for (size_t i = 0; i < size; i++) {
        g_state ^= g_state << 13;
        g_state ^= g_state >> 7;
        g_state ^= g_state << 17;
        p[i] = (uint8_t)(g_state >> 24);
    }
}
