/* OpenCSI cross-check programs: shared helpers. AGPL-3.0-or-later, as the srsRAN library they link. */
#include "common.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

const char* opt_str(int argc, char** argv, const char* name, const char* fallback)
{
  for (int i = 1; i + 1 < argc; i++) {
    if (strcmp(argv[i], name) == 0) {
      return argv[i + 1];
    }
  }
  return fallback;
}

long opt_long(int argc, char** argv, const char* name, long fallback)
{
  const char* s = opt_str(argc, argv, name, NULL);
  return s ? strtol(s, NULL, 10) : fallback;
}

double opt_double(int argc, char** argv, const char* name, double fallback)
{
  const char* s = opt_str(argc, argv, name, NULL);
  return s ? strtod(s, NULL) : fallback;
}

srsran_cell_t make_cell(uint32_t pci, uint32_t nof_prb, uint32_t nof_ports)
{
  srsran_cell_t cell;
  memset(&cell, 0, sizeof(cell));
  cell.id              = pci;
  cell.nof_prb         = nof_prb;
  cell.nof_ports       = nof_ports;
  cell.cp              = SRSRAN_CP_NORM;
  cell.phich_length    = SRSRAN_PHICH_NORM;
  cell.phich_resources = SRSRAN_PHICH_R_1;
  cell.frame_type      = SRSRAN_FDD;
  return cell;
}

void die(const char* prog, const char* msg, const char* what)
{
  fprintf(stderr, "%s: %s%s%s\n", prog, msg, what ? ": " : "", what ? what : "");
  exit(2);
}
