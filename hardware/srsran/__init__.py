"""srsRAN 4G with the CSI-recording patch: the build (:mod:`.build`), the ZeroMQ cell the real srsue camps
on (:mod:`.zmq`; :mod:`.zmq_ue` runs a fresh one per srsue start, the rehearsal's ``srsue_command``), the
offline cross-check of srsRAN's estimator against the twin's (:mod:`.crosscheck`, :mod:`.xcheck_run`) and
``[channel] estimator = "srsran"`` (:mod:`.estimator`).

srsRAN 4G (github.com/srsran/srsRAN_4G, tag ``release_23_11``; AGPL-3.0) is srsLTE's successor with the
same PHY. None of its source is in this repository: only the patch (``opencsi-csi-log.patch``) and our
own programs (``crosscheck/``), built against a source folder the user supplies.
"""
