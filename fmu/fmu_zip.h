/*
 * fmu_zip: extracts a ZIP archive (an FMU) into a directory. Stored and deflated entries (zlib's raw
 * inflate), CRC-32 checked; no ZIP64, no encryption, no multi-disk archives (FMUs need none of them).
 * Entry names that could escape the directory (absolute, "..", backslashes) are refused; sizes are bounded
 * (FMU_ZIP_MAX_ENTRY_BYTES per entry, FMU_ZIP_MAX_TOTAL_BYTES in all) so that a hostile archive cannot fill
 * the disk.
 *
 * Memory: reads the whole archive into memory for the call and frees it before returning. Start-up only;
 * no global state.
 */
#ifndef FMU_ZIP_H
#define FMU_ZIP_H

#include "tank_error.h"

#define FMU_ZIP_MAX_ENTRY_BYTES (256u * 1024u * 1024u)
#define FMU_ZIP_MAX_TOTAL_BYTES (1024u * 1024u * 1024u)

typedef enum {
    FMU_ZIP_OK = 0,
    FMU_ZIP_ERR_IO,     /* the archive cannot be read or a file cannot be written (err has errno) */
    FMU_ZIP_ERR_FORMAT, /* not a ZIP archive, a damaged one, or a feature it does not support */
    FMU_ZIP_ERR_UNSAFE, /* an entry name that would leave the directory, or an entry too large */
    FMU_ZIP_ERR_NOMEM,  /* out of memory */
} fmu_zip_status_t;

/* Extracts every entry of the archive at zip_path below the existing directory dir. On failure err names
 * the archive, the entry and the problem; what was extracted so far stays (the caller removes dir). */
fmu_zip_status_t fmu_zip_extract(const char *zip_path, const char *dir, tank_error_t *err);

#endif
