#include "flash_fake.h"

#include <string.h>

static bool spend(struct flash_fake *f)
{
    if (f->ops_left < 0) {
        return true;
    }
    if (f->ops_left == 0) {
        f->powered = false;
        return false;
    }
    f->ops_left--;
    return true;
}

static int ff_erase(void *ctx, uint32_t off, uint32_t len)
{
    struct flash_fake *f = ctx;
    if (off % f->sector_size != 0u || len % f->sector_size != 0u || off > f->size ||
        len > f->size - off) {
        return FH_ERR_INVAL;
    }
    for (uint32_t s = off; s < off + len; s += f->sector_size) {
        if (!f->powered) {
            return FH_ERR_IO;
        }
        if (!spend(f)) {
            memset(&f->mem[s], 0xFF, f->sector_size / 2u);   /* torn erase */
            return FH_ERR_IO;
        }
        memset(&f->mem[s], 0xFF, f->sector_size);
        f->n_erases++;
    }
    return FH_OK;
}

static int ff_write(void *ctx, uint32_t off, const void *data, uint32_t len)
{
    struct flash_fake *f = ctx;
    const uint8_t *d = data;
    if (off % f->word_size != 0u || len % f->word_size != 0u || off > f->size ||
        len > f->size - off) {
        return FH_ERR_INVAL;
    }
    for (uint32_t w = 0; w < len; w += f->word_size) {
        if (!f->powered) {
            return FH_ERR_IO;
        }
        for (uint32_t i = 0; i < f->word_size; i++) {
            if (f->mem[off + w + i] != 0xFFu) {
                return FH_ERR_STATE;   /* only erased cells can be programmed */
            }
        }
        if (!spend(f)) {
            for (uint32_t i = 0; i < f->word_size / 2u; i++) {   /* torn write */
                f->mem[off + w + i] = d[w + i];
            }
            return FH_ERR_IO;
        }
        memcpy(&f->mem[off + w], &d[w], f->word_size);
        f->n_writes++;
    }
    return FH_OK;
}

static int ff_read(void *ctx, uint32_t off, void *data, uint32_t len)
{
    struct flash_fake *f = ctx;
    if (off > f->size || len > f->size - off) {
        return FH_ERR_INVAL;
    }
    memcpy(data, &f->mem[off], len);
    return FH_OK;
}

static const struct hal_flash_ops ff_ops = { .erase = ff_erase, .write = ff_write, .read = ff_read };

void flash_fake_init(struct flash_fake *f, struct hal_flash *hal, uint8_t *mem, uint32_t size,
                     uint32_t sector_size, uint32_t word_size)
{
    memset(f, 0, sizeof *f);
    f->mem = mem;
    f->size = size;
    f->sector_size = sector_size;
    f->word_size = word_size;
    f->ops_left = -1;
    f->powered = true;
    memset(mem, 0xFF, size);
    hal->ops = &ff_ops;
    hal->ctx = f;
}

void flash_fake_cut_after(struct flash_fake *f, long n)
{
    f->ops_left = n;
}

void flash_fake_power_on(struct flash_fake *f)
{
    f->powered = true;
    f->ops_left = -1;
}
