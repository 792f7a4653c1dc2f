/* OpenCSI cross-check programs: shared helpers (options, the cell). Built against srsRAN 4G release_23_11
 * with the CSI-recording patch by `opencsi srsran build`; AGPL-3.0-or-later, as the library they link. */
#ifndef OPENCSI_XCHECK_COMMON_H
#define OPENCSI_XCHECK_COMMON_H

#include "srsran/srsran.h"

/* The value of option --name in argv, or fallback. */
const char* opt_str(int argc, char** argv, const char* name, const char* fallback);
long        opt_long(int argc, char** argv, const char* name, long fallback);
double      opt_double(int argc, char** argv, const char* name, double fallback);

/* An FDD cell with a normal cyclic prefix and PHICH (Ng = 1, normal duration), as srsenb.conf.example's. */
srsran_cell_t make_cell(uint32_t pci, uint32_t nof_prb, uint32_t nof_ports);

/* Exit 2 with a one-line message. */
void die(const char* prog, const char* msg, const char* what);

#endif
