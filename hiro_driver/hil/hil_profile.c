#include "hil_profile.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FLASH_WORDS (256u * 1024u / 2u) /* the ATmega2560's 256 KiB */

static uint64_t *profile;
static const char *profile_path;

int hil_profile_open(const char *path)
{
    profile = calloc(FLASH_WORDS, sizeof profile[0]);
    profile_path = path;
    return profile ? 0 : -1;
}

void hil_profile_add(uint32_t byte_address, uint64_t cycles)
{
    if (profile && byte_address / 2 < FLASH_WORDS)
        profile[byte_address / 2] += cycles;
}

void hil_profile_zero(void)
{
    if (profile)
        memset(profile, 0, FLASH_WORDS * sizeof profile[0]);
}

void hil_profile_write(void)
{
    FILE *f;
    uint32_t w;
    if (!profile)
        return;
    f = fopen(profile_path, "w");
    if (!f) {
        fprintf(stderr, "hiro_hil_sim: cannot write %s: %s\n", profile_path, strerror(errno));
        return;
    }
    for (w = 0; w < FLASH_WORDS; w++)
        if (profile[w])
            fprintf(f, "%lu %llu\n", (unsigned long)w * 2, (unsigned long long)profile[w]);
    fclose(f);
}
