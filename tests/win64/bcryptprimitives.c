/* Test only, never packaged: Wine 8.0's bcryptprimitives.dll lacks ProcessPrng (present on
 * Windows 10 and later), which Rust's standard library imports for its random seeds. This
 * stand-in, placed next to the test master, forwards it to RtlGenRandom (advapi32's
 * SystemFunction036) so that the FMU's DLL loads under Wine. */
#include <windows.h>

BOOLEAN WINAPI SystemFunction036(PVOID buffer, ULONG length);

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T length) {
    while (length > 0) {
        ULONG n = length > 0x40000000 ? 0x40000000 : (ULONG)length;
        if (!SystemFunction036(data, n)) return FALSE;
        data += n;
        length -= n;
    }
    return TRUE;
}
