#define _POSIX_C_SOURCE 200809L
#include "flash_file.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define CHUNK 4096u

static int rd(struct flash_file *f, uint32_t off, void *data, uint32_t len)
{
    uint8_t *p = data;
    while (len > 0u) {
        const ssize_t n = pread(f->fd, p, len, (off_t)off);
        if (n <= 0) {
            f->last_errno = n < 0 ? errno : EIO;
            return FH_ERR_IO;
        }
        p += n;
        off += (uint32_t)n;
        len -= (uint32_t)n;
    }
    return FH_OK;
}

static int wr(struct flash_file *f, uint32_t off, const void *data, uint32_t len)
{
    const uint8_t *p = data;
    while (len > 0u) {
        const ssize_t n = pwrite(f->fd, p, len, (off_t)off);
        if (n <= 0) {
            f->last_errno = n < 0 ? errno : EIO;
            return FH_ERR_IO;
        }
        p += n;
        off += (uint32_t)n;
        len -= (uint32_t)n;
    }
    return FH_OK;
}

static int ffile_read(void *ctx, uint32_t off, void *data, uint32_t len)
{
    struct flash_file *f = ctx;
    if (off > f->size || len > f->size - off) {
        return FH_ERR_INVAL;
    }
    return rd(f, off, data, len);
}

static int ffile_erase(void *ctx, uint32_t off, uint32_t len)
{
    struct flash_file *f = ctx;
    if (off % f->sector_size != 0u || len % f->sector_size != 0u || off > f->size ||
        len > f->size - off) {
        return FH_ERR_INVAL;
    }
    uint8_t ff[CHUNK];
    memset(ff, 0xFF, sizeof ff);
    for (uint32_t done = 0; done < len;) {
        const uint32_t n = len - done < CHUNK ? len - done : CHUNK;
        const int err = wr(f, off + done, ff, n);
        if (err != FH_OK) {
            return err;
        }
        done += n;
    }
    return FH_OK;
}

static int ffile_write(void *ctx, uint32_t off, const void *data, uint32_t len)
{
    struct flash_file *f = ctx;
    if (off % f->word_size != 0u || len % f->word_size != 0u || off > f->size ||
        len > f->size - off) {
        return FH_ERR_INVAL;
    }
    uint8_t cur[CHUNK];
    for (uint32_t done = 0; done < len;) {
        const uint32_t n = len - done < CHUNK ? len - done : CHUNK;
        int err = rd(f, off + done, cur, n);
        if (err != FH_OK) {
            return err;
        }
        for (uint32_t i = 0; i < n; i++) {
            if (cur[i] != 0xFFu) {
                return FH_ERR_STATE;   /* only erased cells can be programmed */
            }
        }
        err = wr(f, off + done, (const uint8_t *)data + done, n);
        if (err != FH_OK) {
            return err;
        }
        done += n;
    }
    return FH_OK;   /* a reset is a process exit here: the page cache keeps what was written */
}

static const struct hal_flash_ops ffile_ops = {
    .erase = ffile_erase, .write = ffile_write, .read = ffile_read,
};

int flash_file_open(struct flash_file *f, struct hal_flash *hal, const char *path, uint32_t size,
                    uint32_t sector_size, uint32_t word_size, char *detail, size_t detail_len)
{
    if (f == NULL || hal == NULL || path == NULL || sector_size == 0u || word_size == 0u ||
        size % sector_size != 0u || sector_size % word_size != 0u) {
        return FH_ERR_INVAL;
    }
    memset(f, 0, sizeof *f);
    f->size = size;
    f->sector_size = sector_size;
    f->word_size = word_size;
    f->fd = open(path, O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    struct stat st;
    if (f->fd < 0 || fstat(f->fd, &st) != 0) {
        f->last_errno = errno;
        if (detail != NULL) {
            (void)snprintf(detail, detail_len, "cannot open flash file: %s", strerror(errno));
        }
        if (f->fd >= 0) {
            close(f->fd);
        }
        return FH_ERR_IO;
    }
    if ((uint64_t)st.st_size < size) {
        /* A new (or short) part comes erased. */
        const uint32_t from = (uint32_t)st.st_size - (uint32_t)st.st_size % sector_size;
        const int err = ffile_erase(f, from, size - from);
        if (err != FH_OK) {
            if (detail != NULL) {
                (void)snprintf(detail, detail_len, "cannot extend flash file: %s",
                               strerror(f->last_errno));
            }
            close(f->fd);
            return err;
        }
    }
    hal->ops = &ffile_ops;
    hal->ctx = f;
    return FH_OK;
}

void flash_file_close(struct flash_file *f)
{
    if (f != NULL && f->fd >= 0) {
        close(f->fd);
        f->fd = -1;
    }
}
