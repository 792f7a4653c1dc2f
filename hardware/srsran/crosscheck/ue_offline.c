/* opencsi-ue-offline: srsue's downlink receive chain on recorded IQ samples, writing the CSI files.
 *
 *   opencsi-ue-offline --in FILE [--pci 1] [--prb 100] [--max-subframes 0] [--fil-order 4]
 *                      [--fil-stddev 1.0] [--snr-estim-alg refs] [--correct-sync-error 0]
 *                      [--interpolate-subframe 0] [--cfo-ref-mask 1023]
 *
 * FILE is one receive antenna's little-endian complex float32 samples at srsRAN's rate for --prb
 * (srsran_sampling_freq_hz: 23.04 Msps for 100 PRB). The chain is srsue's (srsue/src/phy/sync.cc,
 * phy_common.cc, lte/cc_worker.cc), with srsue's default [phy] settings (srsue/src/main.cc):
 *   - cell sync: srsran_ue_sync in PSS mode, the cell's PCI given (srsue finds it by cell search first),
 *     srsue's CFO loop and SFO settings (sync::set_ue_sync_opts), the reference-signal CFO fed back every
 *     subframe (sync.cc: srsran_ue_sync_set_cfo_ref with chest_res.cfo);
 *   - MIB: srsran_ue_mib_decode in subframe 0 gives the SFN and the number of ports, as srsue's
 *     sfn_sync does; no subframe is estimated before it;
 *   - every later subframe: srsran_ue_dl_decode_fft_estimate with the chest settings of
 *     phy_common::set_ue_dl_cfg, which runs srsran_chest_dl_estimate_cfg and (patch) appends ce.txt,
 *     else.txt and info.txt, in $SRSRAN_CSI_DIR or the working directory.
 * Prints one line per event and a summary. AGPL-3.0-or-later, as the srsRAN library it links. */
#include "common.h"
#include "srsran/phy/ue/ue_dl_csi_log.h"
#include <stdio.h>
#include <string.h>

static FILE* in_file   = NULL;
static int   in_eof    = 0;
static long  in_read   = 0;

static int recv_cb(void* h, cf_t* data[SRSRAN_MAX_CHANNELS], uint32_t nsamples, srsran_timestamp_t* t)
{
  (void)h;
  (void)t;
  size_t n = in_eof ? 0 : fread(data[0], sizeof(cf_t), nsamples, in_file);
  in_read += (long)n;
  if (n < nsamples) {
    in_eof = 1;
    memset(&data[0][n], 0, sizeof(cf_t) * (nsamples - n));
  }
  return (int)nsamples;
}

/* srsue's sync::set_ue_sync_opts with the defaults of srsue/src/main.cc */
static void set_ue_sync_opts(srsran_ue_sync_t* q)
{
  srsran_ue_sync_set_cfo_ema(q, DEFAULT_CFO_EMA_TRACK);
  srsran_ue_sync_set_cfo_tol(q, 1.0f); /* phy.cfo_correct_tol_hz */
  srsran_ue_sync_set_cfo_loop_bw(
      q, DEFAULT_CFO_BW_PSS, DEFAULT_CFO_BW_REF, DEFAULT_CFO_PSS_MIN, DEFAULT_CFO_REF_MIN, DEFAULT_CFO_PSS_MIN,
      DEFAULT_PSS_STABLE_TIMEOUT);
  srsran_ue_sync_set_sfo_correct_period(q, DEFAULT_SAMPLE_OFFSET_CORRECT_PERIOD);
  srsran_ue_sync_set_sfo_ema(q, DEFAULT_SFO_EMA_COEFF);
}

/* phy_common::set_ue_dl_cfg with srsue's defaults, overridable by options */
static void set_chest_cfg(srsran_chest_dl_cfg_t* c, int argc, char** argv)
{
  memset(c, 0, sizeof(*c));
  c->filter_coef[0] = (float)opt_long(argc, argv, "--fil-order", 4);
  c->filter_coef[1] = (float)opt_double(argc, argv, "--fil-stddev", 1.0);
  c->filter_type    = SRSRAN_CHEST_FILTER_GAUSS;
  const char* alg   = opt_str(argc, argv, "--snr-estim-alg", "refs");
  c->noise_alg      = strcmp(alg, "refs") == 0    ? SRSRAN_NOISE_ALG_REFS
                      : strcmp(alg, "empty") == 0 ? SRSRAN_NOISE_ALG_EMPTY
                                                  : SRSRAN_NOISE_ALG_PSS;
  c->rsrp_neighbour       = false;
  c->sync_error_enable    = opt_long(argc, argv, "--correct-sync-error", 0) != 0;
  c->estimator_alg        = opt_long(argc, argv, "--interpolate-subframe", 0) ? SRSRAN_ESTIMATOR_ALG_INTERPOLATE
                                                                              : SRSRAN_ESTIMATOR_ALG_AVERAGE;
  uint32_t mask           = (uint32_t)opt_long(argc, argv, "--cfo-ref-mask", 1023);
  c->cfo_estimate_enable  = mask != 0;
  c->cfo_estimate_sf_mask = mask;
}

int main(int argc, char** argv)
{
  const char* in_path = opt_str(argc, argv, "--in", NULL);
  uint32_t    pci     = (uint32_t)opt_long(argc, argv, "--pci", 1);
  uint32_t    nof_prb = (uint32_t)opt_long(argc, argv, "--prb", 100);
  long        max_sf  = opt_long(argc, argv, "--max-subframes", 0);
  if (in_path == NULL) {
    die(argv[0], "usage: --in FILE [--pci N] [--prb N] [--max-subframes N] (see the source's header)", NULL);
  }
  if (!srsran_nofprb_isvalid(nof_prb) || pci > 503) {
    die(argv[0], "invalid --prb or --pci", NULL);
  }
  in_file = fopen(in_path, "rb");
  if (in_file == NULL) {
    die(argv[0], "cannot open", in_path);
  }
  srsran_cell_t cell   = make_cell(pci, nof_prb, 1); /* the ports come from the MIB */
  uint32_t      sf_len = SRSRAN_SF_LEN_PRB(nof_prb);
  cf_t*         buf[SRSRAN_MAX_CHANNELS] = {NULL};
  buf[0]                                 = srsran_vec_cf_malloc(3 * sf_len);

  srsran_ue_sync_t ue_sync;
  if (srsran_ue_sync_init_multi(&ue_sync, nof_prb, false, recv_cb, 1, in_file) ||
      srsran_ue_sync_set_cell(&ue_sync, cell)) {
    die(argv[0], "srsran_ue_sync_init_multi/set_cell failed", NULL);
  }
  set_ue_sync_opts(&ue_sync);
  srsran_ue_sync_reset(&ue_sync);

  srsran_ue_mib_t ue_mib;
  srsran_cell_t   mib_cell = cell;
  mib_cell.nof_ports       = 0; /* blind detection of 1, 2 or 4 ports, as srsran_ue_mib_sync_set_cell does */
  if (srsran_ue_mib_init(&ue_mib, buf[0], nof_prb) || srsran_ue_mib_set_cell(&ue_mib, mib_cell)) {
    die(argv[0], "srsran_ue_mib_init failed", NULL);
  }
  srsran_ue_dl_t     ue_dl;
  srsran_ue_dl_cfg_t ue_dl_cfg;
  memset(&ue_dl_cfg, 0, sizeof(ue_dl_cfg));
  set_chest_cfg(&ue_dl_cfg.chest_cfg, argc, argv);
  if (srsran_ue_dl_init(&ue_dl, buf, nof_prb, 1)) {
    die(argv[0], "srsran_ue_dl_init failed", NULL);
  }

  int      camped = 0;
  uint32_t tti = 0, sfn = 0;
  long     n_est = 0, n_sync = 0;
  while (!in_eof && (max_sf <= 0 || n_est < max_sf)) {
    int ret = srsran_ue_sync_zerocopy(&ue_sync, buf, 3 * sf_len);
    if (ret < 0) {
      die(argv[0], "srsran_ue_sync_zerocopy failed", NULL);
    }
    if (ret != 1 || in_eof) {
      continue;
    }
    n_sync++;
    uint32_t sf_idx = srsran_ue_sync_get_sfidx(&ue_sync);
    if (!camped) {
      if (sf_idx != 0) {
        continue;
      }
      uint8_t bch[SRSRAN_BCH_PAYLOAD_LEN];
      int     sfn_offset = 0;
      int mib = srsran_ue_mib_decode(&ue_mib, bch, &cell.nof_ports, &sfn_offset);
      if (mib != SRSRAN_UE_MIB_FOUND) {
        printf("MIB: not found in subframe 0 after %ld samples (%d)\n", in_read, mib);
        continue;
      }
      srsran_pbch_mib_unpack(bch, &cell, &sfn);
      sfn = (sfn + (uint32_t)sfn_offset) % 1024;
      if (srsran_ue_dl_set_cell(&ue_dl, cell)) {
        die(argv[0], "srsran_ue_dl_set_cell failed", NULL);
      }
      printf("MIB: PCI=%u PRB=%u ports=%u SFN=%u after %ld samples\n", cell.id, cell.nof_prb, cell.nof_ports, sfn,
             in_read);
      camped = 1;
      continue; /* the MIB's subframe is not estimated: srsue camps from the next one (sfn_sync, then sync) */
    }
    tti = (sfn * 10 + sf_idx) % 10240;
    srsran_dl_sf_cfg_t sf;
    ZERO_OBJECT(sf);
    sf.tti     = tti;
    sf.sf_type = SRSRAN_SF_NORM;
    if (srsran_ue_dl_decode_fft_estimate(&ue_dl, &sf, &ue_dl_cfg) < 0) {
      die(argv[0], "srsran_ue_dl_decode_fft_estimate failed", NULL);
    }
    n_est++;
    if (ue_dl.chest_res.cfo != 0.0f) {
      srsran_ue_sync_set_cfo_ref(&ue_sync, ue_dl.chest_res.cfo);
    }
    if (sf_idx == 9) {
      sfn = (sfn + 1) % 1024;
    }
  }
  srsran_ue_dl_csi_log_flush();
  printf("done: %ld samples read, %ld subframes synchronised, %ld estimated, CFO %.1f Hz, last TTI %u\n", in_read,
         n_sync, n_est, srsran_ue_sync_get_cfo(&ue_sync), tti);
  srsran_ue_dl_free(&ue_dl);
  srsran_ue_mib_free(&ue_mib);
  srsran_ue_sync_free(&ue_sync);
  fclose(in_file);
  free(buf[0]);
  return camped ? 0 : 1;
}
