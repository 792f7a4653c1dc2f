/* opencsi-enbtx: the downlink of an idle LTE cell, one complex-float file, as srsRAN's eNodeB makes it.
 *
 *   opencsi-enbtx --out FILE [--pci 1] [--prb 100] [--ports 4] [--subframes 100] [--tti0 0]
 *
 * Per subframe srsran_enb_dl_put_base (PSS/SSS, the CRS of every port, PBCH, PCFICH with CFI 1) and
 * srsran_enb_dl_gen_signal (the IFFT with srsRAN's normalisation), then each port's SRSRAN_SF_LEN_PRB(prb)
 * samples, port after port: the file is [subframes][ports][samples] little-endian complex float32.
 * AGPL-3.0-or-later, as the srsRAN library it links. */
#include "common.h"
#include <stdio.h>

int main(int argc, char** argv)
{
  const char* out_path = opt_str(argc, argv, "--out", NULL);
  uint32_t    pci      = (uint32_t)opt_long(argc, argv, "--pci", 1);
  uint32_t    nof_prb  = (uint32_t)opt_long(argc, argv, "--prb", 100);
  uint32_t    ports    = (uint32_t)opt_long(argc, argv, "--ports", 4);
  long        n_sf     = opt_long(argc, argv, "--subframes", 100);
  uint32_t    tti0     = (uint32_t)opt_long(argc, argv, "--tti0", 0);
  if (out_path == NULL) {
    die(argv[0], "usage: --out FILE [--pci N] [--prb N] [--ports 1|2|4] [--subframes N] [--tti0 N]", NULL);
  }
  if (!srsran_nofprb_isvalid(nof_prb) || (ports != 1 && ports != 2 && ports != 4) || pci > 503 || n_sf < 1) {
    die(argv[0], "invalid --prb, --ports, --pci or --subframes", NULL);
  }
  srsran_cell_t cell   = make_cell(pci, nof_prb, ports);
  uint32_t      sf_len = SRSRAN_SF_LEN_PRB(nof_prb);
  cf_t*         out[SRSRAN_MAX_PORTS] = {NULL};
  for (uint32_t p = 0; p < SRSRAN_MAX_PORTS; p++) {
    out[p] = srsran_vec_cf_malloc(sf_len);
  }
  srsran_enb_dl_t enb_dl;
  if (srsran_enb_dl_init(&enb_dl, out, nof_prb) || srsran_enb_dl_set_cell(&enb_dl, cell)) {
    die(argv[0], "srsran_enb_dl_init/set_cell failed", NULL);
  }
  FILE* f = fopen(out_path, "wb");
  if (f == NULL) {
    die(argv[0], "cannot open", out_path);
  }
  for (long i = 0; i < n_sf; i++) {
    srsran_dl_sf_cfg_t dl_sf;
    ZERO_OBJECT(dl_sf);
    dl_sf.tti     = (tti0 + (uint32_t)i) % 10240;
    dl_sf.cfi     = 1;
    dl_sf.sf_type = SRSRAN_SF_NORM;
    srsran_enb_dl_put_base(&enb_dl, &dl_sf);
    srsran_enb_dl_gen_signal(&enb_dl);
    for (uint32_t p = 0; p < ports; p++) {
      fwrite(out[p], sizeof(cf_t), sf_len, f);
    }
  }
  fclose(f);
  srsran_enb_dl_free(&enb_dl);
  for (uint32_t p = 0; p < SRSRAN_MAX_PORTS; p++) {
    free(out[p]);
  }
  printf("wrote %ld subframes x %u ports x %u samples to %s\n", n_sf, ports, sf_len, out_path);
  return 0;
}
