"""The HIRO board firmware in simulation: the firmware's ``.elf`` on a simulated ATmega2560
(``hiro_driver/hil``'s ``hiro_hil_sim``, libsimavr) with the hand's plant on its pins."""
