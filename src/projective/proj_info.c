/* proj_info.c - subsfm_proj_info_init(), the initialiser every other growing
 * struct of the API has (issue 10). */
#include "core/core.h"
#include <string.h>

void subsfm_proj_info_init(subsfm_proj_info *info)
{
    if (info == NULL) return;
    memset(info, 0, sizeof *info);
    info->struct_size = sizeof *info;
}
