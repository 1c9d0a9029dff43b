/* The simulated MCU's cycle profile (hiro_hil_sim --profile FILE): awake cycles per flash
 * word, written at exit as text lines "byte_address cycles" (hiro_driver.hil.mcu reads them).
 * An interrupt's entry counts at the instruction it interrupted; sleep does not count. */
#ifndef HIL_PROFILE_H
#define HIL_PROFILE_H

#include <stdint.h>

/* Starts counting (0 on success); without a call the other functions do nothing. */
int hil_profile_open(const char *path);
void hil_profile_add(uint32_t byte_address, uint64_t cycles);
void hil_profile_zero(void);
void hil_profile_write(void);

#endif
