#include "fmu_zip.h"

#include <errno.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <zlib.h>

enum {
    EOCD_SIG = 0x06054b50,
    CDH_SIG = 0x02014b50,
    LFH_SIG = 0x04034b50,
    EOCD_LEN = 22,
    CDH_LEN = 46,
    LFH_LEN = 30,
};

static uint32_t rd16(const unsigned char *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8;
}

static uint32_t rd32(const unsigned char *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static fmu_zip_status_t read_all(const char *path, unsigned char **data, size_t *size, tank_error_t *err)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        tank_error_set_errno(err, errno, "cannot open %s", path);
        return FMU_ZIP_ERR_IO;
    }
    fmu_zip_status_t st = FMU_ZIP_OK;
    long n = -1;
    if (fseek(f, 0, SEEK_END) == 0) {
        n = ftell(f);
    }
    if (n < 0 || fseek(f, 0, SEEK_SET) != 0) {
        tank_error_set_errno(err, errno, "cannot read %s", path);
        (void)fclose(f);
        return FMU_ZIP_ERR_IO;
    }
    if ((unsigned long)n > FMU_ZIP_MAX_TOTAL_BYTES) {
        tank_error_set(err, "%s: %ld bytes: larger than the %u bytes an FMU may have here", path, n,
                       FMU_ZIP_MAX_TOTAL_BYTES);
        (void)fclose(f);
        return FMU_ZIP_ERR_UNSAFE;
    }
    *size = (size_t)n;
    *data = malloc(*size + 1u);
    if (*data == NULL) {
        tank_error_set(err, "%s: out of memory for %zu bytes", path, *size);
        st = FMU_ZIP_ERR_NOMEM;
    } else if (fread(*data, 1, *size, f) != *size) {
        tank_error_set_errno(err, errno, "cannot read %s", path);
        st = FMU_ZIP_ERR_IO;
    }
    (void)fclose(f);
    return st;
}

/* A name that stays inside the directory: relative, no "." or ".." component, no backslash. */
static bool safe_name(const char *name)
{
    if (name[0] == '\0' || name[0] == '/' || strchr(name, '\\') != NULL || strchr(name, ':') != NULL) {
        return false;
    }
    const char *p = name;
    while (*p != '\0') {
        const char *slash = strchr(p, '/');
        const size_t len = slash != NULL ? (size_t)(slash - p) : strlen(p);
        if ((len == 1 && p[0] == '.') || (len == 2 && p[0] == '.' && p[1] == '.')) {
            return false;
        }
        if (slash == NULL) {
            break;
        }
        p = slash + 1;
    }
    return true;
}

/* mkdir -p of every directory in path up to its last '/' (or all of it when whole is true). */
static fmu_zip_status_t make_dirs(char *path, size_t skip, bool whole, tank_error_t *err)
{
    const size_t len = strlen(path);
    for (size_t i = skip + 1; i <= len; ++i) {
        if (path[i] != '/' && !(whole && i == len)) {
            continue;
        }
        const char keep = path[i];
        path[i] = '\0';
        if (mkdir(path, 0700) != 0 && errno != EEXIST) {
            tank_error_set_errno(err, errno, "cannot create directory %s", path);
            path[i] = keep;
            return FMU_ZIP_ERR_IO;
        }
        path[i] = keep;
    }
    return FMU_ZIP_OK;
}

static fmu_zip_status_t inflate_into(const unsigned char *src, size_t src_len, unsigned char *dst,
                                     size_t dst_len)
{
    z_stream z;
    memset(&z, 0, sizeof z);
    if (inflateInit2(&z, -MAX_WBITS) != Z_OK) {
        return FMU_ZIP_ERR_NOMEM;
    }
    z.next_in = (Bytef *)(uintptr_t)src;
    z.avail_in = (uInt)src_len;
    z.next_out = dst;
    z.avail_out = (uInt)dst_len;
    const int rc = inflate(&z, Z_FINISH);
    const bool complete = rc == Z_STREAM_END && z.total_out == dst_len;
    (void)inflateEnd(&z);
    return complete ? FMU_ZIP_OK : FMU_ZIP_ERR_FORMAT;
}

typedef struct {
    const char *zip_path;
    const unsigned char *data;
    size_t size;
    const char *dir;
    size_t total;
    tank_error_t *err;
} zip_job_t;

static fmu_zip_status_t bad(zip_job_t *job, const char *entry, const char *what)
{
    tank_error_set(job->err, "%s: %s%s%s", job->zip_path, entry != NULL ? entry : "",
                   entry != NULL ? ": " : "", what);
    return FMU_ZIP_ERR_FORMAT;
}

static fmu_zip_status_t write_file(zip_job_t *job, const char *path, const unsigned char *bytes, size_t n)
{
    FILE *f = fopen(path, "wb");
    if (f == NULL) {
        tank_error_set_errno(job->err, errno, "cannot create %s", path);
        return FMU_ZIP_ERR_IO;
    }
    const bool ok = fwrite(bytes, 1, n, f) == n;
    if (fclose(f) != 0 || !ok) {
        tank_error_set_errno(job->err, errno, "cannot write %s", path);
        return FMU_ZIP_ERR_IO;
    }
    return FMU_ZIP_OK;
}

/* One central-directory entry at cd; *next receives the offset of the following one. */
static fmu_zip_status_t extract_entry(zip_job_t *job, size_t cd, size_t *next)
{
    const unsigned char *h = job->data + cd;
    if (cd + CDH_LEN > job->size || rd32(h) != CDH_SIG) {
        return bad(job, NULL, "damaged central directory");
    }
    const uint32_t flags = rd16(h + 8), method = rd16(h + 10), crc = rd32(h + 16);
    const uint32_t csize = rd32(h + 20), usize = rd32(h + 24);
    const uint32_t name_len = rd16(h + 28), extra_len = rd16(h + 30), comment_len = rd16(h + 32);
    const uint32_t local = rd32(h + 42);
    *next = cd + CDH_LEN + name_len + extra_len + comment_len;
    if (*next > job->size || name_len == 0 || name_len >= 512u) {
        return bad(job, NULL, "damaged central directory (entry name)");
    }
    char name[512];
    memcpy(name, h + CDH_LEN, name_len);
    name[name_len] = '\0';
    if (!safe_name(name)) {
        tank_error_set(job->err, "%s: entry '%s': a name that leaves the archive's directory; refused",
                       job->zip_path, name);
        return FMU_ZIP_ERR_UNSAFE;
    }
    if ((flags & 1u) != 0) {
        return bad(job, name, "encrypted entries are not supported");
    }
    if (csize == UINT32_MAX || usize == UINT32_MAX || local == UINT32_MAX) {
        return bad(job, name, "ZIP64 entries are not supported");
    }
    if (usize > FMU_ZIP_MAX_ENTRY_BYTES || job->total + usize > FMU_ZIP_MAX_TOTAL_BYTES) {
        tank_error_set(
            job->err,
            "%s: entry '%s': %u bytes: more than an FMU may unpack to here (%u per entry, %u in all)",
            job->zip_path, name, usize, FMU_ZIP_MAX_ENTRY_BYTES, FMU_ZIP_MAX_TOTAL_BYTES);
        return FMU_ZIP_ERR_UNSAFE;
    }
    job->total += usize;
    char path[1024];
    const int plen = snprintf(path, sizeof path, "%s/%s", job->dir, name);
    if (plen < 0 || (size_t)plen >= sizeof path) {
        return bad(job, name, "path too long");
    }
    const size_t skip = strlen(job->dir);
    if (name[name_len - 1] == '/') {
        return make_dirs(path, skip, true, job->err);
    }
    const unsigned char *lh = job->data + local;
    if ((size_t)local + LFH_LEN > job->size || rd32(lh) != LFH_SIG) {
        return bad(job, name, "damaged local header");
    }
    const size_t start = (size_t)local + LFH_LEN + rd16(lh + 26) + rd16(lh + 28);
    if (start > job->size || job->size - start < csize) {
        return bad(job, name, "data beyond the end of the archive");
    }
    fmu_zip_status_t st = make_dirs(path, skip, false, job->err);
    if (st != FMU_ZIP_OK) {
        return st;
    }
    unsigned char *out = malloc(usize > 0 ? usize : 1u);
    if (out == NULL) {
        tank_error_set(job->err, "%s: entry '%s': out of memory for %u bytes", job->zip_path, name, usize);
        return FMU_ZIP_ERR_NOMEM;
    }
    if (method == 0) {
        if (csize != usize) {
            st = bad(job, name, "stored entry with two sizes");
        } else {
            memcpy(out, job->data + start, usize);
        }
    } else if (method == 8) {
        st = inflate_into(job->data + start, csize, out, usize);
        if (st != FMU_ZIP_OK) {
            st = bad(job, name, "deflated data does not inflate to its size");
        }
    } else {
        st = bad(job, name, "compression method other than stored (0) or deflate (8)");
    }
    if (st == FMU_ZIP_OK && (uint32_t)crc32(0L, out, usize) != crc) {
        st = bad(job, name, "CRC-32 mismatch (damaged archive)");
    }
    if (st == FMU_ZIP_OK) {
        st = write_file(job, path, out, usize);
    }
    free(out);
    return st;
}

fmu_zip_status_t fmu_zip_extract(const char *zip_path, const char *dir, tank_error_t *err)
{
    unsigned char *data = NULL;
    size_t size = 0;
    fmu_zip_status_t st = read_all(zip_path, &data, &size, err);
    if (st != FMU_ZIP_OK) {
        free(data);
        return st;
    }
    zip_job_t job = {.zip_path = zip_path, .data = data, .size = size, .dir = dir, .err = err};
    /* The end-of-central-directory record: the last signature within the 64 KiB comment window. */
    size_t eocd = SIZE_MAX;
    if (size >= EOCD_LEN) {
        const size_t lowest = size > EOCD_LEN + 65535u ? size - EOCD_LEN - 65535u : 0;
        for (size_t i = size - EOCD_LEN + 1; i-- > lowest;) {
            if (rd32(data + i) == EOCD_SIG) {
                eocd = i;
                break;
            }
        }
    }
    if (eocd == SIZE_MAX) {
        st = bad(&job, NULL, "not a ZIP archive (no end of central directory); an FMU is a ZIP file");
    } else if (rd16(data + eocd + 4) != 0 || rd16(data + eocd + 6) != 0) {
        st = bad(&job, NULL, "multi-disk archives are not supported");
    } else {
        const uint32_t entries = rd16(data + eocd + 10);
        size_t cd = rd32(data + eocd + 16);
        for (uint32_t i = 0; i < entries && st == FMU_ZIP_OK; ++i) {
            size_t next = 0;
            st = extract_entry(&job, cd, &next);
            cd = next;
        }
    }
    free(data);
    return st;
}
