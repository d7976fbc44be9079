/*
 * forcehil port/linux: a file-backed flash with the rules of a real part (as
 * port/fake/flash_fake): sector erase, word writes, only erased words written.
 * A missing or short file is created/extended erased (0xFF).
 */
#ifndef FH_FLASH_FILE_H
#define FH_FLASH_FILE_H

#include <stddef.h>
#include <stdint.h>

#include "hal.h"

struct flash_file {
    int fd;
    uint32_t size, sector_size, word_size;
    int last_errno;
};

/**
 * @retval 0 open; *hal is ready
 * @retval FH_ERR_INVAL NULL argument or bad geometry
 * @retval FH_ERR_IO open/extend failed (detail says why)
 */
int flash_file_open(struct flash_file *f, struct hal_flash *hal, const char *path, uint32_t size,
                    uint32_t sector_size, uint32_t word_size, char *detail, size_t detail_len);
void flash_file_close(struct flash_file *f);

#endif
